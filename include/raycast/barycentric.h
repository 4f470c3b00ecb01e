#pragma once
// Where on a triangle a ray meets it: barycentric coordinates (textbook step: the
// hit's surface coordinates, computed once for the winning hit).

#include <Eigen/Core>

#include "raycast/ray.h"

namespace raycast {

// The barycentric coordinates (u, v) of the point where the ray's line meets the
// plane of triangle (a, b, c): point = (1 - u - v) a + u b + v c, in the listed
// corner order. Computed from the same sheared edge functions as the watertight
// test (Woop, Benthin and Wald, JCGT 2013): u = V / (U + V + W), v = W / (U + V + W).
// (0, 0) when the ray is parallel to the triangle or the triangle has no area.
Eigen::Vector2d triangle_barycentrics(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                      const Eigen::Vector3d& c, const Ray& ray);

}  // namespace raycast
