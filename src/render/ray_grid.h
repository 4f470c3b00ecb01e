#pragma once
// The viewing rays of a whole image, set up once per image (private to the library).
//
// viewing_ray computes, per pixel, u_s from the column, v_s from the row, and the
// direction ((-f w) + u_s u) + v_s v coefficient by coefficient. The part that
// depends only on the column, (-f w) + u_s u, is the same for every row, and v_s
// only on the row: computed once each, with the same expressions on the same
// operands (no FMA contraction), they give each pixel's ray bit for bit.
// tests/render/render_pipeline_test.cpp checks this against viewing_ray.

#include <vector>

#include <Eigen/Core>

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

}  // namespace raycast::detail
