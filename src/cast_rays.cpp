#include "raycast/cast_rays.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "raycast/barycentric.h"
#include "raycast/limits.h"

namespace raycast {

namespace {

bool usable_coordinate(double x) { return std::isfinite(x) && std::abs(x) <= max_coordinate; }

[[noreturn]] void bad_ray(const char* argument, std::size_t k, const std::string& problem) {
  throw std::invalid_argument(std::string(argument) + ": ray " + std::to_string(k) + " " + problem);
}

// The corners of a triangle hit, in the listed order.
std::array<Eigen::Vector3d, 3> hit_corners(const Scene& scene, const Hit& hit) {
  if (const auto* triangle = std::get_if<Triangle>(&scene.objects[hit.object])) return triangle->corners;
  const Mesh& mesh = std::get<Mesh>(scene.objects[hit.object]);
  const auto& corners = mesh.triangles[hit.triangle];
  return {mesh.vertices[corners[0]], mesh.vertices[corners[1]], mesh.vertices[corners[2]]};
}

// Writes ray k's result: its hit if it lies within t_max, else a miss.
void store(const Scene& scene, const RayBatch& batch, std::size_t k, const Ray& ray,
           const std::optional<Hit>& hit, const HitArrays& out) {
  if (!hit || !(hit->t <= batch.max_t(k))) {
    out.t[k] = std::numeric_limits<double>::infinity();
    out.object[k] = -1;
    out.primitive[k] = -1;
    std::fill_n(out.uv + 2 * k, 2, 0.0);
    std::fill_n(out.normal + 3 * k, 3, 0.0);
    return;
  }
  out.t[k] = hit->t;
  out.object[k] = hit->object;
  out.primitive[k] = hit->triangle;
  Eigen::Vector2d uv(0, 0);
  if (!std::holds_alternative<Sphere>(scene.objects[hit->object]) &&
      !std::holds_alternative<Plane>(scene.objects[hit->object])) {
    const auto corners = hit_corners(scene, *hit);
    uv = triangle_barycentrics(corners[0], corners[1], corners[2], ray);
  }
  out.uv[2 * k] = uv.x();
  out.uv[2 * k + 1] = uv.y();
  for (int axis = 0; axis < 3; ++axis) out.normal[3 * k + axis] = hit->normal[axis];
}

// The rays of one run, each as first_hit finds it: through the BVH, runs that share
// an origin and a t_min go in sixteen-ray bundles, others one ray at a time.
void cast_run(const Scene& scene, const SceneBvh& bvh, const RayBatch& batch, std::size_t first,
              std::size_t count, const std::optional<BvhOrigin>& shared_origin, Accelerator accelerator,
              const HitArrays& out, const CancelFlag* cancel) {
  constexpr std::size_t run = 16;
  std::array<Ray, run> rays;
  std::array<std::optional<Hit>, run> hits;
  for (std::size_t start = first; start < first + count; start += run) {
    // Checked per run: a run of the exhaustive loop over a big mesh takes milliseconds.
    if (cancel && cancel->load(std::memory_order_relaxed)) return;
    const std::size_t n = std::min(run, first + count - start);
    for (std::size_t r = 0; r < n; ++r) rays[r] = batch.ray(start + r);
    const bool one_t_min = batch.t_min_stride == 0;
    if (accelerator == Accelerator::exhaustive) {
      for (std::size_t r = 0; r < n; ++r) hits[r] = first_hit(scene, rays[r], batch.min_t(start + r));
    } else if (shared_origin && one_t_min) {
      first_hits_bvh(scene, bvh, *shared_origin, std::span<const Ray>(rays.data(), n), batch.min_t(start), hits);
    } else {
      for (std::size_t r = 0; r < n; ++r) {
        const double min_t = batch.min_t(start + r);
        const auto found = intersect_scene_bvh(bvh, rays[r], min_t);
        hits[r] = found ? std::optional<Hit>(complete_hit(scene, rays[r], *found)) : std::nullopt;
      }
    }
    for (std::size_t r = 0; r < n; ++r) store(scene, batch, start + r, rays[r], hits[r], out);
  }
}

}  // namespace

void check_ray_batch(const RayBatch& batch) {
  // In parallel: a check of 10 M rays should cost no more than a small part of casting them.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, batch.count, batch_grain),
                    [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t k = range.begin(); k != range.end(); ++k) {
      const double* o = batch.origins + k * batch.origin_stride;
      const double* d = batch.directions + k * batch.direction_stride;
      if (!(usable_coordinate(o[0]) && usable_coordinate(o[1]) && usable_coordinate(o[2])))
        bad_ray("origins", k, "has a component that is not finite or exceeds 1e60 in magnitude");
      if (!(usable_coordinate(d[0]) && usable_coordinate(d[1]) && usable_coordinate(d[2])))
        bad_ray("directions", k, "has a component that is not finite or exceeds 1e60 in magnitude");
      if (d[0] == 0 && d[1] == 0 && d[2] == 0) bad_ray("directions", k, "is the zero vector");
      const double low = batch.min_t(k), high = batch.max_t(k);
      if (std::isnan(low)) bad_ray("t_min", k, "is NaN");
      if (std::isnan(high)) bad_ray("t_max", k, "is NaN");
      if (low > high) bad_ray("t_min", k, "exceeds t_max");
    }
  });
}

void cast_rays(const Scene& scene, const SceneBvh& bvh, const RayBatch& batch, const HitArrays& out,
               const CancelFlag* cancel, Accelerator accelerator) {
  // One origin for every ray (a camera, a lidar): its per-origin values are made once.
  std::optional<BvhOrigin> shared_origin;
  if (batch.origin_stride == 0 && batch.count > 0)
    shared_origin = make_bvh_origin(bvh, batch.ray(0).origin);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, batch.count, batch_grain),
                    [&](const tbb::blocked_range<std::size_t>& range) {
    cast_run(scene, bvh, batch, range.begin(), range.size(), shared_origin, accelerator, out, cancel);
  });
  if (cancel && cancel->load()) throw Cancelled();
}

}  // namespace raycast
