#pragma once
// The viewing rays of a whole image, set up once per image (private to the library).
//
// viewing_ray computes, per pixel, u_s from the column, v_s from the row, and the
// direction ((-f w) + u_s u) + v_s v coefficient by coefficient. The part that
// depends only on the column, (-f w) + u_s u, is the same for every row, and v_s
// only on the row: computed once each, with the same expressions on the same
// operands (no FMA contraction), they give each pixel's ray bit for bit.
// tests/render/render_pipeline_test.cpp checks this against viewing_ray.

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Core>

#include "bvh/bvh_traverse_kernel.h"

#include "raycast/camera.h"
#include "raycast/ray.h"

namespace raycast::detail {

// Per column and per row the parts of an image's viewing rays.
struct RayGrid {
  Eigen::Vector3d eye, v;
  std::vector<Eigen::Vector3d> column_part;  // (-f w) + u_s(j) u for column j
  std::vector<double> row_v;                 // v_s(i) for row i
};

// The grid of camera's image_width x image_height image (sizes > 0).
inline RayGrid make_ray_grid(const Camera& camera, int image_width, int image_height) {
  RayGrid grid{camera.eye, camera.v, {}, {}};
  grid.column_part.resize(static_cast<std::size_t>(image_width));
  grid.row_v.resize(static_cast<std::size_t>(image_height));
  const Eigen::Vector3d forward = -camera.focal_length * camera.w;
  for (int j = 0; j < image_width; ++j) {
    const double u_s = (-camera.width / 2 + camera.shift_u) + (camera.width / image_width) * (j + 0.5);
    grid.column_part[static_cast<std::size_t>(j)] = forward + u_s * camera.u;
  }
  for (int i = 0; i < image_height; ++i)
    grid.row_v[static_cast<std::size_t>(i)] =
        (camera.height / 2 + camera.shift_v) - (camera.height / image_height) * (i + 0.5);
  return grid;
}

// viewing_ray(camera, i, j, ...) from the grid: the same bits.
inline Ray grid_ray(const RayGrid& grid, int i, int j) {
  return Ray{grid.eye, grid.column_part[static_cast<std::size_t>(j)] + grid.row_v[static_cast<std::size_t>(i)] * grid.v};
}

// The least and greatest of a set of vectors' components axis by axis, and whether every
// component is finite (std::min and std::max pass a NaN over, so that is checked apart).
struct PartHull {
  double low[3], high[3];
  bool finite;
};

// The hull of value(k, axis) over k in [first, end) (not empty).
template <typename Value>
PartHull part_hull(int first, int end, const Value& value) {
  PartHull hull{};
  hull.finite = true;
  for (int axis = 0; axis < 3; ++axis) {
    hull.low[axis] = hull.high[axis] = value(first, axis);
    for (int k = first; k < end; ++k) {
      const double x = value(k, axis);
      hull.low[axis] = std::min(hull.low[axis], x), hull.high[axis] = std::max(hull.high[axis], x);
      hull.finite = hull.finite && std::isfinite(x);
    }
  }
  return hull;
}

// The hull of the column parts c_j of columns [j0, j1) (not empty).
inline PartHull column_hull(const RayGrid& grid, int j0, int j1) {
  return part_hull(j0, j1, [&](int j, int axis) { return grid.column_part[static_cast<std::size_t>(j)][axis]; });
}

// The hull of the row products fl(r_i v) of rows [i0, i1) (not empty), as grid_ray forms them.
inline PartHull row_hull(const RayGrid& grid, int i0, int i1) {
  return part_hull(i0, i1, [&](int i, int axis) { return grid.row_v[static_cast<std::size_t>(i)] * grid.v[axis]; });
}

// The hull of the directions of the rays in the rows and columns whose parts' hulls
// these are. Component a of a direction is fl(c_j[a] + fl(r_i v[a])) (c_j the column
// part, r_i the row's v_s), and rounding is monotonic: fl(x + y) never decreases as x or
// y grows. So over the block the least component is fl(min c_j[a] + min fl(r_i v[a])),
// which is itself a ray's (that of the column and row attaining the two minima), and the
// greatest likewise: the same values as the least and greatest taken over the rays
// (where zeros of both signs tie, either sign may be the one kept; the cull reads a
// zero's sign nowhere). Every component lies between them, so all are finite when both
// are and no part is a NaN.
inline DirectionHull block_hull(const PartHull& columns, const PartHull& rows) {
  DirectionHull hull{};
  hull.finite = columns.finite && rows.finite;
  for (int axis = 0; axis < 3; ++axis) {
    hull.lo[axis] = columns.low[axis] + rows.low[axis];
    hull.hi[axis] = columns.high[axis] + rows.high[axis];
    hull.finite = hull.finite && std::isfinite(hull.lo[axis]) && std::isfinite(hull.hi[axis]);
  }
  return hull;
}

// The hull of the directions of the rays in rows [i0, i1) and columns [j0, j1) (each
// range not empty), from the grid's parts alone, without the rays.
inline DirectionHull block_hull(const RayGrid& grid, int i0, int i1, int j0, int j1) {
  return block_hull(column_hull(grid, j0, j1), row_hull(grid, i0, i1));
}

}  // namespace raycast::detail
