#pragma once
// A ray: the textbook's e + t d.

#include <Eigen/Core>

namespace raycast {

// Points origin + t * direction. The direction is not normalized: a viewing ray
// reaches the image plane at t = 1, which is what makes min_t = 1 cull the space
// between the eye and the image plane.
struct Ray {
  Eigen::Vector3d origin;
  Eigen::Vector3d direction;
};

// The point at parameter t along the ray.
inline Eigen::Vector3d point_at(const Ray& ray, double t) {
  return ray.origin + t * ray.direction;
}

}  // namespace raycast
