#pragma once
// Ray-plane intersection (textbook step: plane).

#include <optional>

#include <Eigen/Core>

#include "raycast/ray.h"

namespace raycast {

// An infinite plane through `point`; `normal` is unit length (the loader normalizes it).
struct Plane {
  Eigen::Vector3d point{0, 0, 0};
  Eigen::Vector3d normal{0, 0, 1};
};

// t = (p0 - e).n / (d.n) when that is >= min_t. A ray parallel to the plane, or
// one whose origin lies in it, has no hit.
std::optional<double> intersect_plane(const Plane& plane, const Ray& ray, double min_t);

}  // namespace raycast
