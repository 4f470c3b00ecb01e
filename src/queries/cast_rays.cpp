#include "raycast/cast_rays.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "raycast/barycentric.h"
#include "raycast/limits.h"
#include "raycast/triangle.h"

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

// Writes ray k's miss.
void store_miss(std::size_t k, const HitArrays& out) {
  out.t[k] = std::numeric_limits<double>::infinity();
  out.object[k] = -1;
  out.primitive[k] = -1;
  std::fill_n(out.uv + 2 * k, 2, 0.0);
  std::fill_n(out.normal + 3 * k, 3, 0.0);
}

// Writes ray k's hit with its barycentrics (u, v).
void store_hit(std::size_t k, double t, int object, int primitive, Eigen::Vector2d uv, const Eigen::Vector3d& normal,
               const HitArrays& out) {
  out.t[k] = t;
  out.object[k] = object;
  out.primitive[k] = primitive;
  out.uv[2 * k] = uv.x();
  out.uv[2 * k + 1] = uv.y();
  for (int axis = 0; axis < 3; ++axis) out.normal[3 * k + axis] = normal[axis];
}

// Writes ray k's result: its hit if it lies within t_max, else a miss. A triangle's
// corners come from the tree when ref has them (the same bits, already in cache).
void store(const Scene& scene, const SceneBvh& bvh, const RayBatch& batch, std::size_t k, const Ray& ray,
           const std::optional<Hit>& hit, BvhTriangleRef ref, const HitArrays& out) {
  if (!hit || !(hit->t <= batch.max_t(k))) return store_miss(k, out);
  Eigen::Vector2d uv(0, 0);
  if (!std::holds_alternative<Sphere>(scene.objects[hit->object]) &&
      !std::holds_alternative<Plane>(scene.objects[hit->object])) {
    const auto corners = ref.packet != nullptr ? listed_corners(bvh, ref) : hit_corners(scene, *hit);
    uv = triangle_barycentrics(corners[0], corners[1], corners[2], ray);
  }
  store_hit(k, hit->t, hit->object, hit->triangle, uv, hit->normal, out);
}

// A group of rays of the batch, by index, each as first_hit finds it: through the
// BVH, rays that share an origin and a t_min go in bundles of sixteen (neighbouring
// pixels are the best bundles), others through the batch form, whose interleaved walks
// stay in flight longer over a group of more rays.
class GroupTracer {
 public:
  static constexpr std::size_t bundle_size = 16;
  static constexpr std::size_t group_size = 128;

  GroupTracer(const Scene& scene, const SceneBvh& bvh, const RayBatch& batch,
              const std::optional<BvhOrigin>& shared_origin, Accelerator accelerator, const HitArrays& out)
      : scene_(scene), bvh_(bvh), batch_(batch), shared_origin_(shared_origin), accelerator_(accelerator), out_(out) {}

  void trace(const std::size_t* indices, std::size_t n) {
    for (std::size_t r = 0; r < n; ++r) rays_[r] = batch_.ray(indices[r]);
    const std::span<BvhTriangleRef> refs(refs_.data(), n);
    if (accelerator_ == Accelerator::exhaustive) {
      for (std::size_t r = 0; r < n; ++r) hits_[r] = first_hit(scene_, rays_[r], batch_.min_t(indices[r]));
      std::ranges::fill(refs, BvhTriangleRef{});
      for (std::size_t r = 0; r < n; ++r) store_result(r, indices[r], hits_[r]);
    } else if (shared_origin_ && batch_.t_min_stride == 0) {
      // Rays from one origin (a camera's): in bundles, as the renderer traces them.
      intersect_scene_bvh(bvh_, *shared_origin_, std::span<const Ray>(rays_.data(), n), batch_.min_t(0),
                          std::span(found_.data(), n), refs);
      for (std::size_t r = 0; r < n; ++r) store_result(r, indices[r], found_[r]);
    } else {
      // Any rays: the batch form, which interleaves the walks on big trees.
      for (std::size_t r = 0; r < n; ++r) min_t_[r] = batch_.min_t(indices[r]);
      intersect_scene_bvh(bvh_, std::span<const Ray>(rays_.data(), n), std::span<const double>(min_t_.data(), n),
                          std::span(found_.data(), n), refs);
      for (std::size_t r = 0; r < n; ++r) store_result(r, indices[r], found_[r]);
    }
  }

 private:
  // Writes the result of rays_[r] (ray k of the batch) from its first hit, a Hit or a
  // PreliminaryHit: a miss, or a hit beyond t_max, as a miss; a triangle of the tree with its
  // barycentrics, and its normal when the hit has none yet (triangle_normal's bits), from
  // the tree's corners read once (a triangle hit by the ray before takes that ray's normal:
  // the same corners, the same bits); any other hit completed from the scene.
  template <typename FirstHit>
  void store_result(std::size_t r, std::size_t k, const std::optional<FirstHit>& hit) {
    if (!hit || !(hit->t <= batch_.max_t(k))) return store_miss(k, out_);
    const BvhTriangleRef ref = refs_[r];
    if (ref.packet == nullptr) {
      if constexpr (std::is_same_v<FirstHit, Hit>)
        store(scene_, bvh_, batch_, k, rays_[r], hit, ref, out_);
      else
        store(scene_, bvh_, batch_, k, rays_[r], complete_hit(scene_, rays_[r], *hit), ref, out_);
      return;
    }
    const auto corners = listed_corners(bvh_, ref);
    const Eigen::Vector2d uv = triangle_barycentrics(corners[0], corners[1], corners[2], rays_[r]);
    if constexpr (std::is_same_v<FirstHit, Hit>) {
      store_hit(k, hit->t, hit->object, hit->triangle, uv, hit->normal, out_);
    } else {
      if (ref != last_ref_)
        last_ref_ = ref, last_normal_ = triangle_normal(corners[0], corners[1], corners[2]);
      store_hit(k, hit->t, hit->object, hit->triangle, uv, last_normal_, out_);
    }
  }

  const Scene& scene_;
  const SceneBvh& bvh_;
  const RayBatch& batch_;
  const std::optional<BvhOrigin>& shared_origin_;
  Accelerator accelerator_;
  const HitArrays& out_;
  std::array<Ray, group_size> rays_;
  std::array<std::optional<Hit>, group_size> hits_;
  std::array<double, group_size> min_t_;
  std::array<std::optional<PreliminaryHit>, group_size> found_;
  std::array<BvhTriangleRef, group_size> refs_;
  BvhTriangleRef last_ref_;  // the last tree triangle whose normal was computed: last_normal_
  Eigen::Vector3d last_normal_;
};

bool cancelled(const CancelFlag* cancel) { return cancel && cancel->load(std::memory_order_relaxed); }

// Whether ray k passes every check below (one verdict, no branch).
bool usable_ray(const RayBatch& batch, std::size_t k) {
  const double* o = batch.origins + k * batch.origin_stride;
  const double* d = batch.directions + k * batch.direction_stride;
  // |x| <= max_coordinate is false for NaN and infinities: usable_coordinate's verdict;
  // low <= high is false when either is NaN.
  const double low = batch.min_t(k), high = batch.max_t(k);
  return (std::abs(o[0]) <= max_coordinate) & (std::abs(o[1]) <= max_coordinate) &
         (std::abs(o[2]) <= max_coordinate) & (std::abs(d[0]) <= max_coordinate) &
         (std::abs(d[1]) <= max_coordinate) & (std::abs(d[2]) <= max_coordinate) &
         ((d[0] != 0) | (d[1] != 0) | (d[2] != 0)) & (low <= high);
}

// A double's magnitude as an integer: its bits without the sign. These order like the
// magnitudes, with the infinities and then the NaNs above every finite value.
inline std::uint64_t magnitude_bits(double x) { return std::bit_cast<std::uint64_t>(x) & ~(std::uint64_t{1} << 63); }

// What, added to a magnitude_bits value, carries into bit 63 exactly when that value is above
// max_coordinate's (a NaN, an infinity or a huge value): no sum reaches 2^64.
inline constexpr std::uint64_t beyond_max_coordinate = (std::uint64_t{1} << 63) - 1 - std::bit_cast<std::uint64_t>(max_coordinate);

// usable_ray for rays first .. first + n - 1 of a batch whose directions lie end to end
// (stride 3), whose origin is shared or end to end and whose t range is shared or one per
// ray, in integer operations whose bit 63 collects every failure: no branch and no
// floating-point compare per value, so the compiler vectorises the loops.
bool usable_contiguous_rays(const RayBatch& batch, std::size_t first, std::size_t n) {
  std::uint64_t failures = 0;
  const double* d = batch.directions + 3 * first;
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint64_t x = magnitude_bits(d[3 * k]), y = magnitude_bits(d[3 * k + 1]), z = magnitude_bits(d[3 * k + 2]);
    // (x | y | z) - 1 wraps around to 2^64 - 1 exactly when the direction is zero.
    failures |= (x + beyond_max_coordinate) | (y + beyond_max_coordinate) | (z + beyond_max_coordinate) | ((x | y | z) - 1);
  }
  const double* o = batch.origins + first * batch.origin_stride;
  for (std::size_t i = 0; i < (batch.origin_stride == 0 ? 3 : 3 * n); ++i)
    failures |= magnitude_bits(o[i]) + beyond_max_coordinate;
  bool usable = (failures >> 63) == 0;
  if (batch.t_min_stride == 0 && batch.t_max_stride == 0) return usable && batch.min_t(0) <= batch.max_t(0);
  for (std::size_t k = first; k < first + n; ++k) usable &= batch.min_t(k) <= batch.max_t(k);  // false for NaN
  return usable;
}

// Which ranges of a batch hold a bad ray: each range gets one verdict without a branch
// per ray, and the lowest failing range is kept, so that the error can name the
// batch's first bad ray whatever the threads did.
class BatchChecker {
 public:
  explicit BatchChecker(const RayBatch& batch)
      : batch_(batch),
        contiguous_(batch.direction_stride == 3 && (batch.origin_stride == 0 || batch.origin_stride == 3)),
        first_bad_range_(batch.count) {}

  // Whether rays first .. first + n - 1 are all usable and no range has failed so far
  // (once one has, the rest are only checked); a failing range is remembered.
  bool check(std::size_t first, std::size_t n) {
    bool usable;
    if (contiguous_) {
      usable = usable_contiguous_rays(batch_, first, n);
    } else {
      usable = true;
      for (std::size_t k = first; k != first + n; ++k) usable &= usable_ray(batch_, k);
    }
    if (usable) return first_bad_range_.load(std::memory_order_relaxed) == batch_.count;
    std::size_t seen = first_bad_range_.load();
    while (first < seen && !first_bad_range_.compare_exchange_weak(seen, first)) {
    }
    return false;
  }

  // After every range was checked: throws for the batch's first bad ray, if any.
  void throw_first_bad_ray() const {
    for (std::size_t k = first_bad_range_.load(); k < batch_.count; ++k) {
      const double* o = batch_.origins + k * batch_.origin_stride;
      const double* d = batch_.directions + k * batch_.direction_stride;
      if (!(usable_coordinate(o[0]) && usable_coordinate(o[1]) && usable_coordinate(o[2])))
        bad_ray("origins", k, "has a component that is not finite or exceeds 1e60 in magnitude");
      if (!(usable_coordinate(d[0]) && usable_coordinate(d[1]) && usable_coordinate(d[2])))
        bad_ray("directions", k, "has a component that is not finite or exceeds 1e60 in magnitude");
      if (d[0] == 0 && d[1] == 0 && d[2] == 0) bad_ray("directions", k, "is the zero vector");
      const double low = batch_.min_t(k), high = batch_.max_t(k);
      if (std::isnan(low)) bad_ray("t_min", k, "is NaN");
      if (std::isnan(high)) bad_ray("t_max", k, "is NaN");
      if (low > high) bad_ray("t_min", k, "exceeds t_max");
    }
  }

 private:
  const RayBatch& batch_;
  bool contiguous_;
  std::atomic<std::size_t> first_bad_range_;
};

}  // namespace

void check_ray_batch(const RayBatch& batch) {
  // In parallel: a check of 10 M rays should cost no more than a small part of casting them.
  BatchChecker checker(batch);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, batch.count, batch_grain),
                    [&](const tbb::blocked_range<std::size_t>& range) { checker.check(range.begin(), range.size()); });
  checker.throw_first_bad_ray();
}

void cast_rays(const Scene& scene, const SceneBvh& bvh, const RayBatch& batch, const HitArrays& out,
               const CancelFlag* cancel, Accelerator accelerator) {
  // One origin for every ray (a camera, a lidar): its per-origin values are made once.
  std::optional<BvhOrigin> shared_origin;
  if (batch.origin_stride == 0 && batch.count > 0 && usable_coordinate(batch.origins[0]) &&
      usable_coordinate(batch.origins[1]) && usable_coordinate(batch.origins[2]))
    shared_origin = make_bvh_origin(bvh, batch.ray(0).origin);
  // Cancel is checked per group: a group of the exhaustive loop over a big mesh takes
  // milliseconds. Each band or range of rays is checked just before it is traced (one
  // read of the rays from memory, not two); a bad one is not traced, and once every
  // range is checked the batch's first bad ray is reported.
  BatchChecker checker(batch);
  const std::size_t width = batch.image_width;
  if (width > 0 && batch.count % width == 0) {
    // An image's rays, row by row: traced in 4 x 4 pixel blocks, bands of four rows at a time.
    const std::size_t height = batch.count / width, bands = (height + 3) / 4;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, bands), [&](const tbb::blocked_range<std::size_t>& range) {
      GroupTracer tracer(scene, bvh, batch, shared_origin, accelerator, out);
      std::size_t indices[GroupTracer::bundle_size];
      for (std::size_t band = range.begin(); band != range.end(); ++band) {
        const std::size_t first_row = 4 * band, rows = std::min<std::size_t>(4, height - first_row);
        if (!checker.check(first_row * width, rows * width)) continue;
        for (std::size_t j0 = 0; j0 < width; j0 += 4) {
          if (cancelled(cancel)) return;
          std::size_t n = 0;
          for (std::size_t i = 4 * band; i < std::min(4 * band + 4, height); ++i)
            for (std::size_t j = j0; j < std::min(j0 + 4, width); ++j) indices[n++] = i * width + j;
          tracer.trace(indices, n);
        }
      }
    });
  } else {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, batch.count, batch_grain),
                      [&](const tbb::blocked_range<std::size_t>& range) {
      if (!checker.check(range.begin(), range.size())) return;
      GroupTracer tracer(scene, bvh, batch, shared_origin, accelerator, out);
      std::size_t indices[GroupTracer::group_size];
      const std::size_t step = shared_origin && batch.t_min_stride == 0 ? GroupTracer::bundle_size : GroupTracer::group_size;
      for (std::size_t first = range.begin(); first < range.end(); first += step) {
        if (cancelled(cancel)) return;
        const std::size_t n = std::min(step, range.end() - first);
        for (std::size_t r = 0; r < n; ++r) indices[r] = first + r;
        tracer.trace(indices, n);
      }
    });
  }
  if (cancelled(cancel)) throw Cancelled();
  checker.throw_first_bad_ray();
}

}  // namespace raycast
