#pragma once
// Ray-sphere intersection (textbook step: sphere).

#include <optional>

#include <Eigen/Core>

#include "raycast/ray.h"

namespace raycast {

// A sphere of positive radius.
struct Sphere {
  Eigen::Vector3d center{0, 0, 0};
  double radius = 1;
};

// The smallest t >= min_t where the ray meets the sphere, if any. The eye may be
// inside: then the far root is the hit.
std::optional<double> intersect_sphere(const Sphere& sphere, const Ray& ray, double min_t);

// The outward unit normal at a point on the sphere: (p - c) / r.
Eigen::Vector3d sphere_normal(const Sphere& sphere, const Eigen::Vector3d& point);

}  // namespace raycast
