#pragma once
// Ray-triangle intersection (textbook step: triangle).

#include <array>
#include <optional>

#include <Eigen/Core>

#include "raycast/ray.h"

namespace raycast {

// A single triangle with corners a, b, c.
struct Triangle {
  std::array<Eigen::Vector3d, 3> corners;
};

// The corners of triangle (a, b, c) in the order the watertight test reads them:
// order[k] is the index (0 for a, 1 for b, 2 for c) of the k-th corner when the
// corners are sorted lexicographically by (x, y, z), each coordinate compared by
// IEEE 754 totalOrder (so -0 < +0 and every bit pattern has its place). Every
// listing of the same three points yields the same sorted corners.
std::array<int, 3> canonical_corner_order(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                          const Eigen::Vector3d& c);

// The t >= min_t where the ray meets triangle (a, b, c), if any: the solution of
// e + t d = a + alpha (b - a) + beta (c - a) with alpha, beta >= 0, alpha + beta <= 1,
// computed with the watertight test of Woop, Benthin and Wald (JCGT 2013), so that a
// ray through a shared edge or vertex of a closed mesh never slips through.
// The test reads the corners in canonical_corner_order, so all six listings of one
// triangle give the same hit or miss and the same t bits.
// A ray parallel to the triangle, or a triangle of zero area, has no hit.
std::optional<double> intersect_triangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                         const Eigen::Vector3d& c, const Ray& ray,
                                         double min_t);

// The unit normal normalize((b - a) x (c - a)), never flipped toward the viewer:
// triangle_cross(a, b, c).stableNormalized().
Eigen::Vector3d triangle_normal(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                const Eigen::Vector3d& c);

// The cross product (b - a) x (c - a) that triangle_normal normalises, the same bits.
Eigen::Vector3d triangle_cross(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c);

}  // namespace raycast
