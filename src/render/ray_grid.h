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

// The hull of the directions of the rays in rows [i0, i1) and columns [j0, j1) (each
// range not empty), from the grid's parts alone, without the rays. Component a of a
// direction is fl(c_j[a] + fl(r_i v[a])) (c_j the column part, r_i the row's v_s), and
// rounding is monotonic: fl(x + y) never decreases as x or y grows, and fl(r v[a]) moves
// one way as r grows. So over the block the least component is fl(min c_j[a] + min
// fl(r_i v[a])), which is itself a ray's (that of the column and row attaining the two
// minima), and the greatest likewise: the same bits as the least and greatest taken
// over the rays (the same values: where zeros of both signs tie, either sign may be the
// one kept, and the cull reads a zero's sign nowhere). Every component lies between them,
// so all are finite when both are and no part is a NaN (std::min passes a NaN over).
inline DirectionHull block_hull(const RayGrid& grid, int i0, int i1, int j0, int j1) {
  DirectionHull hull{};
  hull.finite = true;
  for (int axis = 0; axis < 3; ++axis) {
    double column_low = grid.column_part[static_cast<std::size_t>(j0)][axis], column_high = column_low;
    for (int j = j0; j < j1; ++j) {
      const double c = grid.column_part[static_cast<std::size_t>(j)][axis];
      column_low = std::min(column_low, c), column_high = std::max(column_high, c);
      hull.finite = hull.finite && std::isfinite(c);
    }
    double row_low = grid.row_v[static_cast<std::size_t>(i0)] * grid.v[axis], row_high = row_low;
    for (int i = i0; i < i1; ++i) {
      const double p = grid.row_v[static_cast<std::size_t>(i)] * grid.v[axis];
      row_low = std::min(row_low, p), row_high = std::max(row_high, p);
      hull.finite = hull.finite && std::isfinite(p);
    }
    hull.lo[axis] = column_low + row_low;
    hull.hi[axis] = column_high + row_high;
    hull.finite = hull.finite && std::isfinite(hull.lo[axis]) && std::isfinite(hull.hi[axis]);
  }
  return hull;
}

}  // namespace raycast::detail
