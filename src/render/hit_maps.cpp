#include "raycast/hit_maps.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <limits>
#include <optional>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "raycast/bvh.h"
#include "raycast/first_hit.h"

namespace raycast {

namespace {

// Blocks of 4 x 4 pixels go through first_hits_bvh together, as render() traces them.
constexpr int block_width = 4, block_height = 4, block_pixels = block_width * block_height;

template <typename T>
void allocate(std::vector<T>& values, bool wanted, std::size_t count, T miss) {
  if (wanted) values.assign(count, miss);
}

// Writes one pixel's values from its hit (the arrays start out filled with the miss values).
void store_hit(HitMaps& maps, const HitPasses& passes, std::size_t pixel, const Ray& ray, const Hit& hit) {
  if (passes.t) maps.t[pixel] = hit.t;
  if (passes.distance) maps.distance[pixel] = static_cast<float>(hit.t * ray.direction.norm());
  if (passes.object) maps.object[pixel] = hit.object;
  if (passes.primitive) maps.primitive[pixel] = std::max(hit.triangle, 0);
  if (passes.position) {
    const Eigen::Vector3d position = ray.origin + hit.t * ray.direction;
    std::copy(position.data(), position.data() + 3, &maps.position[3 * pixel]);
  }
  if (passes.normal_vector)
    for (int axis = 0; axis < 3; ++axis) maps.normal_vector[3 * pixel + axis] = static_cast<float>(hit.normal[axis]);
}

// Fills the arrays from first_hits_of(rays, n, hits), which finds the first hits of a
// block's n rays.
template <typename FirstHits>
HitMaps cast_with(const Camera& camera, int width, int height, const HitPasses& passes, const RowsDone& rows_done,
                  const FirstHits& first_hits_of) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("image size must be positive");
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  constexpr double infinity = std::numeric_limits<double>::infinity();
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  HitMaps maps;
  maps.width = width;
  maps.height = height;
  allocate(maps.t, passes.t, pixels, infinity);
  allocate(maps.distance, passes.distance, pixels, std::numeric_limits<float>::infinity());
  allocate(maps.object, passes.object, pixels, -1);
  allocate(maps.primitive, passes.primitive, pixels, -1);
  allocate(maps.position, passes.position, 3 * pixels, nan);
  allocate(maps.normal_vector, passes.normal_vector, 3 * pixels, std::numeric_limits<float>::quiet_NaN());

  // Every pixel is written by one task only, so the arrays do not depend on the threads.
  const int bands = (height + block_height - 1) / block_height;
  std::atomic<int> rows_finished = 0;
  tbb::parallel_for(tbb::blocked_range<int>(0, bands), [&](const tbb::blocked_range<int>& range) {
    std::array<std::optional<Hit>, block_pixels> hits;
    for (int band = range.begin(); band != range.end(); ++band) {
      const int first_row = block_height * band, end_row = std::min(first_row + block_height, height);
      for (int j0 = 0; j0 < width; j0 += block_width) {
        std::array<Ray, block_pixels> rays;
        std::array<std::size_t, block_pixels> pixel_of;
        int n = 0;
        for (int i = first_row; i < end_row; ++i)
          for (int j = j0; j < std::min(j0 + block_width, width); ++j) {
            rays[n] = viewing_ray(camera, i, j, width, height);
            pixel_of[n++] = static_cast<std::size_t>(i) * width + j;
          }
        first_hits_of(rays, n, hits);
        for (int k = 0; k < n; ++k)
          if (hits[k]) store_hit(maps, passes, pixel_of[k], rays[k], *hits[k]);
      }
      const int done = rows_finished += end_row - first_row;
      if (rows_done) rows_done(done);
    }
  });
  return maps;
}

using Block = std::array<Ray, block_pixels>;
using BlockHits = std::array<std::optional<Hit>, block_pixels>;

}  // namespace

HitMaps cast_hit_maps(const Scene& scene, const SceneBvh& bvh, const Camera& camera, int width, int height,
                      const HitPasses& passes, const RowsDone& rows_done) {
  // What depends only on the eye, which every viewing ray shares, is computed once.
  const BvhOrigin eye = make_bvh_origin(bvh, camera.eye);
  return cast_with(camera, width, height, passes, rows_done, [&](const Block& rays, int n, BlockHits& hits) {
    first_hits_bvh(scene, bvh, eye, std::span<const Ray>(rays.data(), n), 1.0, hits);
  });
}

HitMaps cast_hit_maps(const Scene& scene, const Camera& camera, int width, int height, const HitPasses& passes,
                      const RowsDone& rows_done) {
  return cast_with(camera, width, height, passes, rows_done, [&](const Block& rays, int n, BlockHits& hits) {
    for (int k = 0; k < n; ++k) hits[k] = first_hit(scene, rays[k], 1.0);
  });
}

}  // namespace raycast
