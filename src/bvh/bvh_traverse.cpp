// Tracing rays through the scene BVH: planes and loose primitives first, then an
// ordered walk of the 8-wide tree (bvh_traverse_kernel.h) with float box tests,
// one ray at a time, four rays together (intersect_scene_bvh4) or up to sixteen
// viewing rays from one eye (first_hits_bvh, the renderer's path).
// Leaves hold packets of four primitives; the AVX2 kernel runs the exact double
// test on a packet's four lanes at once, lane by lane the reference's operations.
//
// Why the float box test never loses a hit the exact double test would find:
//  - Boxes are the primitives' double bounds widened by pad = 2^-18 * extent and
//    rounded outward to float (bvh_build.cpp). The exact tests err by a few ulps
//    of the distance from the origin (under 2^-24 * extent for the origins
//    accepted below), which the pad absorbs; spheres err by up to about
//    4 eps |o - c|^2 / r across the ray, so origins too far for that are refused.
//  - The origin is bracketed by floats strictly below and above it, and each slab
//    bound uses the one that can only widen the slab.
//  - The ray is scaled by a power of two so that its largest component is in
//    [1, 2); components below 2^-60 are treated as zero (their drift across the
//    scene is under 2^-39 * extent, inside the pad), so no 0 * inf makes a NaN.
//  - Each float t has a relative error below 3 * 2^-24; comparisons allow a slack
//    of 4 * 2^-20 relative, and the thresholds min_t and best t are rounded outward.
//    Pruning is strict (entry > best), so equal-t ties are still visited.
//  - The single-ray walk takes each slab's t as one fused multiply-subtract for rays
//    starting near a scene of moderate coordinates (fused_box_test_is_sound, in
//    bvh_traverse_kernel.h, gives the bound: the pad absorbs the extra error).
//  - Bundles of rays that share slabs first test a node against the bundle's range
//    of reciprocals (bvh_traverse_avx2.cpp): rounding is monotonic, so the range's
//    entry is at most, and its exit at least, each ray's own float entry and exit,
//    and that test never drops a child a ray's own test would keep.
// Rays outside these conditions (non-finite data, negative min_t, origins very
// far from the scene) take the exhaustive loop over the same data instead.
// Not covered: a ray lying within rounding of a triangle's plane, where all three
// edge functions of the watertight test are rounding noise and may report a
// "hit" away from the triangle itself.

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>

#include <emmintrin.h>

#include "bvh_leaf.h"
#include "bvh_traverse_kernel.h"
#include "raycast/bvh.h"
#include "raycast/triangle.h"

namespace raycast {

namespace {

using detail::BoxRay;
using detail::direction_is_sound;
using detail::make_origin_brackets;
using detail::origin_is_sound;
using detail::Search;
using detail::traversal_slack;
using detail::TriangleRay;

using detail::TraversalKernel;

// The best kernel tests allow (limit_traversal_kernel).
std::atomic<TraversalKernel> kernel_limit{TraversalKernel::avx512};

// What the CPU offers, asked once (x86-64 builds only have the SIMD kernels).
bool cpu_offers(TraversalKernel kernel) {
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  static const bool avx512 = avx2 && __builtin_cpu_supports("avx512f");
  switch (kernel) {
    case TraversalKernel::avx512: return avx512;
    case TraversalKernel::avx2: return avx2;
    case TraversalKernel::generic: return true;
  }
  return false;
#else
  return kernel == TraversalKernel::generic;
#endif
}

// The kernel to run: the best the CPU offers within the limit.
TraversalKernel chosen_kernel() {
  const TraversalKernel limit = kernel_limit.load(std::memory_order_relaxed);
  if (limit == TraversalKernel::avx512 && cpu_offers(TraversalKernel::avx512)) return TraversalKernel::avx512;
  if (limit != TraversalKernel::generic && cpu_offers(TraversalKernel::avx2)) return TraversalKernel::avx2;
  return TraversalKernel::generic;
}

// When bundles take the AVX-512 leaf test (set_wide_leaf_policy).
std::atomic<detail::WideLeafPolicy> wide_leaf_policy_now{detail::WideLeafPolicy::adaptive};

// Whether the AVX2 walk runs (the avx512 kernel is that walk with AVX-512 leaf tests).
bool simd_walk() { return chosen_kernel() != TraversalKernel::generic; }

}  // namespace

bool detail::traversal_kernel_available(TraversalKernel kernel) { return cpu_offers(kernel); }
TraversalKernel detail::active_traversal_kernel() { return chosen_kernel(); }
void detail::limit_traversal_kernel(TraversalKernel kernel) { kernel_limit = kernel; }
void detail::set_wide_leaf_policy(WideLeafPolicy policy) { wide_leaf_policy_now.store(policy, std::memory_order_relaxed); }
detail::WideLeafPolicy detail::wide_leaf_policy() { return wide_leaf_policy_now.load(std::memory_order_relaxed); }

namespace {

std::optional<PreliminaryHit> result_of(const Search& search) {
  if (!search.found) return std::nullopt;
  return PreliminaryHit{search.best_t, search.best_object, search.best_triangle};
}

// start_ray's answer for a ray the float walk cannot take (box exponents lie within +-1000).
constexpr int no_walk = std::numeric_limits<int>::min();

// The part of prepare_ray that does not depend on the origin's soundness: the
// search reset, the exact-test constants, planes (unless the caller tests them)
// and loose primitives. Returns the box-space exponent when the float walk is
// sound for the ray, else no_walk (a plain int: an optional<int> returned through
// memory costs a store-forwarding stall per ray).
int start_ray(const SceneBvh& bvh, const Ray& ray, double min_t, bool origin_sound, bool test_planes,
              TriangleRay& triangle_ray, Search& search, bool& zero_direction) {
  detail::make_triangle_ray(ray, triangle_ray);
  search.found = false;
  search.best_threshold = std::numeric_limits<float>::infinity();
  search.threshold_scale = 1;
  const double largest = ray.direction.cwiseAbs().maxCoeff();
  zero_direction = largest == 0;
  if (zero_direction) return no_walk;  // no exact test hits along a zero direction
  const bool sound = origin_sound && direction_is_sound(ray, min_t, largest);
  int exponent = 0;
  if (sound) {
    exponent = detail::box_exponent(largest);
    search.threshold_scale = detail::power_of_two(exponent) * (1 + 2 * traversal_slack);
  }
  if (test_planes)
    for (const BvhPlane& plane : bvh.planes)
      if (const auto t = intersect_plane(plane.plane, ray, min_t)) detail::offer(search, *t, plane.object, -1);
  detail::test_primitives(bvh.loose.data(), static_cast<std::uint32_t>(bvh.loose.size()), ray, triangle_ray,
                          min_t, search);
  return sound ? exponent : no_walk;
}

// Finishes a ray that start_ray left without a sound float walk: the exhaustive
// loop over the tree's primitives. Returns false (no walk to do).
bool finish_unsound_ray(const SceneBvh& bvh, const Ray& ray, double min_t, bool zero_direction,
                        const TriangleRay& triangle_ray, Search& search) {
  if (zero_direction || bvh.nodes.empty()) return false;
  with_packets(bvh, [&](const auto* packets) {
    detail::test_packets(packets, static_cast<std::uint32_t>(packet_count(bvh)), ray, triangle_ray, min_t, search);
  });
  return false;
}

// Readies one ray for the tree, in place: its exact-test constants, its search
// with the planes and loose primitives already offered, and its float box form.
// Returns true when the float walk is still to be done; false when the answer is
// already in the search (nothing boxed, a zero direction, or a ray the float
// walk cannot vouch for, which gets the exhaustive loop here).
bool prepare_ray(const SceneBvh& bvh, const Ray& ray, double min_t, TriangleRay& triangle_ray, Search& search,
                 BoxRay& box_ray) {
  const bool origin_sound = origin_is_sound(bvh, ray.origin);
  bool zero_direction = false;
  const auto exponent = start_ray(bvh, ray, min_t, origin_sound, true, triangle_ray, search, zero_direction);
  if (exponent == no_walk) return finish_unsound_ray(bvh, ray, min_t, zero_direction, triangle_ray, search);
  if (bvh.nodes.empty()) return false;
  float below[3], above[3];
  make_origin_brackets(ray.origin, below, above);
  detail::make_box_ray(ray, below, above, min_t, exponent, box_ray);
  return true;
}

// intersect_plane for four rays from one origin, offering each ray only its
// nearest plane hit (the search keeps the minimum, so the others cannot matter).
// The numerator (plane.point - origin) . normal is computed once, by the same
// expression as intersect_plane, and the divisions run side by side.
void offer_shared_origin_planes(const SceneBvh& bvh, const BvhOrigin& origin, const std::array<Ray, 4>& rays,
                                double min_t, const bool* skip, Search* searches) {
  constexpr double infinity = std::numeric_limits<double>::infinity();
  double best_t[4] = {infinity, infinity, infinity, infinity};
  int best_object[4] = {-1, -1, -1, -1};
  for (std::size_t k = 0; k < bvh.planes.size(); ++k) {
    const BvhPlane& plane = bvh.planes[k];
    const double numerator = origin.plane_numerators[k];
    double denominator[4], t[4];
    for (int r = 0; r < 4; ++r) denominator[r] = rays[r].direction.dot(plane.plane.normal);
    for (int r = 0; r < 4; ++r) t[r] = numerator / denominator[r];
    for (int r = 0; r < 4; ++r) {
      // intersect_plane's conditions, then the exhaustive order among plane hits.
      const bool hit = !skip[r] & (denominator[r] != 0) & (t[r] >= min_t);
      const bool better = hit & ((best_object[r] < 0) | (t[r] < best_t[r]) |
                                 ((t[r] == best_t[r]) & (plane.object < best_object[r])));
      best_t[r] = better ? t[r] : best_t[r];
      best_object[r] = better ? plane.object : best_object[r];
    }
  }
  for (int r = 0; r < 4; ++r)
    if (best_object[r] >= 0) detail::offer(searches[r], best_t[r], best_object[r], -1);
}

// prepare_ray for four rays from origin.origin (neighbouring viewing rays): the
// origin's soundness, float brackets and plane numerators come precomputed, from
// the same operations on the same operands, so each ray gets exactly what
// prepare_ray would give it.
void prepare_shared_origin_bundle(const SceneBvh& bvh, const BvhOrigin& origin, const std::array<Ray, 4>& rays,
                                  double min_t, TriangleRay* triangle_rays, Search* searches, BoxRay* box_rays,
                                  bool* walks) {
  int exponents[4];
  bool zero_directions[4];
  for (int r = 0; r < 4; ++r)
    exponents[r] = start_ray(bvh, rays[r], min_t, origin.sound, false, triangle_rays[r], searches[r],
                             zero_directions[r]);
  if (!bvh.planes.empty()) offer_shared_origin_planes(bvh, origin, rays, min_t, zero_directions, searches);
  for (int r = 0; r < 4; ++r) {
    if (exponents[r] == no_walk) {
      walks[r] = finish_unsound_ray(bvh, rays[r], min_t, zero_directions[r], triangle_rays[r], searches[r]);
      continue;
    }
    walks[r] = !bvh.nodes.empty();
    if (walks[r]) detail::make_box_ray(rays[r], origin.below, origin.above, min_t, exponents[r], box_rays[r]);
  }
}

// Whether count rays start at origin bit for bit (so that origin-only values can be shared).
bool all_start_at(const Ray* rays, int count, const Eigen::Vector3d& origin) {
  for (int r = 0; r < count; ++r)
    if (std::memcmp(rays[r].origin.data(), origin.data(), 3 * sizeof(double)) != 0) return false;
  return true;
}

void walk(const SceneBvh& bvh, const Ray& ray, double min_t, const TriangleRay& triangle_ray, Search& search,
          const BoxRay& box_ray) {
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  if (chosen_kernel() != TraversalKernel::generic) {
    detail::traverse_avx2(bvh, ray, triangle_ray, min_t, search, box_ray);
    return;
  }
#endif
  detail::traverse_generic(bvh, ray, triangle_ray, min_t, search, box_ray);
}

}  // namespace

std::optional<PreliminaryHit> intersect_scene_bvh(const SceneBvh& bvh, const Ray& ray,
                                                  double min_t) {
  if (bvh.nodes.empty() && bvh.loose.empty()) {
    // Nothing but planes (or nothing at all): no walk to set up. Planes are in object
    // order, so keeping the first of equal t keeps the lower object, as first_hit does.
    std::optional<PreliminaryHit> nearest;
    for (const BvhPlane& plane : bvh.planes)
      if (const auto t = intersect_plane(plane.plane, ray, min_t); t && (!nearest || *t < nearest->t))
        nearest = PreliminaryHit{*t, plane.object, -1};
    return nearest;
  }
  TriangleRay triangle_ray;
  Search search;
  BoxRay box_ray;
  if (prepare_ray(bvh, ray, min_t, triangle_ray, search, box_ray))
    walk(bvh, ray, min_t, triangle_ray, search, box_ray);
  return result_of(search);
}

namespace {

BvhTriangleRef ref_of(const Search& search) {
  return search.found ? BvhTriangleRef{search.best_packet, search.best_lane} : BvhTriangleRef{};
}

#ifdef RAYCAST_HAVE_SIMD_KERNELS
// The batch form on a scene of planes alone (or nothing): four rays at a time side by
// side, the rest one by one. No hit is a triangle of the tree.
void nearest_planes_batch_avx2(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> min_t,
                               std::span<std::optional<PreliminaryHit>> hits, BvhTriangleRef* refs) {
  std::size_t k = 0;
  for (; k + 4 <= rays.size(); k += 4) detail::nearest_planes_avx2(bvh, rays.data() + k, min_t.data() + k, hits.data() + k);
  for (; k < rays.size(); ++k) hits[k] = intersect_scene_bvh(bvh, rays[k], min_t[k]);
  if (refs) std::fill_n(refs, rays.size(), BvhTriangleRef{});
}

// The batch form with the AVX2 kernel on a tree without loose primitives: rays set up
// four at a time side by side where they allow it, then walked, interleaved on big trees.
void walk_batch_avx2(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> min_t,
                     std::span<std::optional<PreliminaryHit>> hits, BvhTriangleRef* refs) {
  // Interleaving pays where walks wait for memory; below that each ray walks alone.
  const bool interleave = detail::walks_wait_for_memory(bvh);
  const detail::TreeBounds bounds = detail::tree_bounds(bvh);
  // Rays are set up and walked a chunk at a time; an interleaved walk keeps its
  // interleaved_rays walks in flight until the chunk's last few rays. Slot s of the
  // arrays is ray first + s; walk_slots lists the slots whose rays need their walk
  // (the set-up finishes the others: rays that miss the whole tree, most of the
  // incoherent rays into a small scene, never reach a walk).
  constexpr int group = 128;
  static_assert(group % 4 == 0);
  // In a scene without planes, a ray that misses the tree's bounds misses everything:
  // such rays (most incoherent rays into a small scene) are dropped before any set-up,
  // four at a time, and the rest gathered in order; slot s is then ray live_of[s].
  const bool cull = bvh.planes.empty();
  for (std::size_t first = 0; first < rays.size(); first += group) {
    const int chunk_size = static_cast<int>(std::min<std::size_t>(group, rays.size() - first));
    int n = chunk_size;  // the slots: the chunk's rays, or those the cull keeps
    const Ray* chunk_rays = rays.data() + first;
    const double* chunk_min_t = min_t.data() + first;
    Ray live_rays[group];
    double live_min_t[group];
    int live_of[group];
    if (cull) {
      int live = 0, s = 0;
      for (; s + 4 <= n; s += 4) {
        const unsigned meeting = detail::four_may_meet_tree_avx2(bounds, chunk_rays + s, chunk_min_t + s);
        for (int r = 0; r < 4; ++r) live_of[live] = s + r, live += meeting >> r & 1;  // branch-free, as below
      }
      for (; s < n; ++s) live_of[live++] = s;
      for (int l = 0; l < live; ++l) live_rays[l] = chunk_rays[live_of[l]], live_min_t[l] = chunk_min_t[live_of[l]];
      n = live;
      chunk_rays = live_rays;
      chunk_min_t = live_min_t;
    }
    TriangleRay triangle_rays[group];
    BoxRay box_rays[group];
    Search searches[group];
    int walk_slots[group];
    int walking = 0;
    for (int s = 0; s < n;) {
      // Four rays set up side by side where they allow it, else one by one.
      unsigned entering = 0;
      if (s + 4 <= n && detail::prepare_four_rays_avx2(bvh, bounds, chunk_rays + s, chunk_min_t + s, triangle_rays + s,
                                                       searches + s, box_rays + s, entering)) {
        // Branch-free: each slot is written, and counted only when its ray enters.
        for (int r = 0; r < 4; ++r) walk_slots[walking] = s + r, walking += entering >> r & 1;
        s += 4;
        continue;
      }
      searches[s] = Search{};
      walk_slots[walking] = s;
      walking += prepare_ray(bvh, chunk_rays[s], chunk_min_t[s], triangle_rays[s], searches[s], box_rays[s]) ? 1 : 0;
      ++s;
    }
    if (interleave) {
      if (walking > 0)
        detail::traverse_interleaved_avx2(bvh, walking, walk_slots, chunk_rays, triangle_rays, chunk_min_t, searches,
                                          box_rays);
    } else {
      for (int w = 0; w < walking; ++w) {
        const int s = walk_slots[w];
        detail::traverse_avx2(bvh, chunk_rays[s], triangle_rays[s], chunk_min_t[s], searches[s], box_rays[s]);
      }
    }
    // Each slot's result in its ray's place; the rays dropped before the set-up miss.
    std::size_t next = first;  // the chunk's first ray without its result yet
    const auto misses_until = [&](std::size_t end) {
      for (; next < end; ++next) {
        hits[next] = std::nullopt;
        if (refs) refs[next] = BvhTriangleRef{};
      }
    };
    for (int s = 0; s < n; ++s) {
      const std::size_t k = first + static_cast<std::size_t>(cull ? live_of[s] : s);
      misses_until(k);
      hits[k] = result_of(searches[s]);
      if (refs) refs[k] = ref_of(searches[s]);
      next = k + 1;
    }
    misses_until(first + static_cast<std::size_t>(chunk_size));
  }
}
#endif

// The batch form; refs, when given, gets each hit's place in the tree.
void intersect_batch(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> min_t,
                     std::span<std::optional<PreliminaryHit>> hits, BvhTriangleRef* refs) {
  if (min_t.size() != rays.size() || hits.size() != rays.size())
    throw std::invalid_argument("intersect_scene_bvh: rays, min_t and hits differ in size");
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  if (simd_walk() && bvh.loose.empty()) {
    if (bvh.nodes.empty())
      nearest_planes_batch_avx2(bvh, rays, min_t, hits, refs);
    else
      walk_batch_avx2(bvh, rays, min_t, hits, refs);
    return;
  }
#endif
  // Any kernel, any scene: one ray at a time (no refs: these hits are completed from the scene).
  for (std::size_t k = 0; k < rays.size(); ++k) hits[k] = intersect_scene_bvh(bvh, rays[k], min_t[k]);
  if (refs) std::fill_n(refs, rays.size(), BvhTriangleRef{});
}

}  // namespace

void intersect_scene_bvh(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> min_t,
                         std::span<std::optional<PreliminaryHit>> hits) {
  intersect_batch(bvh, rays, min_t, hits, nullptr);
}

void intersect_scene_bvh(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> min_t,
                         std::span<std::optional<PreliminaryHit>> hits, std::span<BvhTriangleRef> refs) {
  if (refs.size() != rays.size()) throw std::invalid_argument("intersect_scene_bvh: rays and refs differ in size");
  intersect_batch(bvh, rays, min_t, hits, refs.data());
}

std::array<Eigen::Vector3d, 3> listed_corners(const SceneBvh& bvh, BvhTriangleRef ref) {
  // The packet holds the corners in canonical order; corner_orders says where each was listed.
  return with_packets(bvh, [&](const auto* packets) {
    const auto& packet = *static_cast<decltype(packets)>(ref.packet);
    const int lane = ref.lane;
    const unsigned order = bvh.corner_orders[static_cast<std::size_t>(&packet - packets) * bvh_packet_width +
                                             static_cast<std::size_t>(lane)];
    std::array<Eigen::Vector3d, 3> listed;
    listed[order & 3] = Eigen::Vector3d(packet.a[0][lane], packet.a[1][lane], packet.a[2][lane]);
    listed[order >> 2 & 3] = Eigen::Vector3d(packet.b[0][lane], packet.b[1][lane], packet.b[2][lane]);
    listed[order >> 4 & 3] = Eigen::Vector3d(packet.c[0][lane], packet.c[1][lane], packet.c[2][lane]);
    return listed;
  });
}

BvhOrigin make_bvh_origin(const SceneBvh& bvh, const Eigen::Vector3d& origin) {
  BvhOrigin o;
  o.origin = origin;
  o.sound = origin_is_sound(bvh, origin);
  if (o.sound) make_origin_brackets(origin, o.below, o.above);
  // The numerator of intersect_plane, the same expression on the same operands.
  o.plane_numerators.reserve(bvh.planes.size());
  for (const BvhPlane& plane : bvh.planes) o.plane_numerators.push_back((plane.plane.point - origin).dot(plane.plane.normal));
  // The whole tree's box, for bundle_misses_tree.
  o.culls = o.sound && !bvh.nodes.empty() && bvh.loose.empty();
  if (o.culls) {
    const detail::TreeBounds bounds = detail::tree_bounds(bvh);
    for (int axis = 0; axis < 3; ++axis) {
      o.box_lower[axis] = static_cast<double>(bounds.lower[axis]) - origin[axis];
      o.box_upper[axis] = static_cast<double>(bounds.upper[axis]) - origin[axis];
      o.culls = o.culls && std::isfinite(o.box_lower[axis]) && std::isfinite(o.box_upper[axis]);
    }
  }
  return o;
}

namespace {

// The searches of four rays, finished: the bundle walk when they can take it together.
void trace_bundle(const SceneBvh& bvh, const BvhOrigin& origin, const std::array<Ray, 4>& rays, double min_t,
                  Search* searches) {
  static_assert(detail::small_bundle == 4);
  TriangleRay triangle_rays[4];
  BoxRay box_rays[4];
  bool walks[4];
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  // The usual bundle (four viewing rays, nothing unusual): set up side by side and walked.
  if (simd_walk() && all_start_at(rays.data(), 4, origin.origin) &&
      detail::prepare_shared_origin_bundle_avx2(bvh, origin, 4, rays.data(), min_t, triangle_rays, searches,
                                                box_rays)) {
    detail::traverse_bundle_avx2(bvh, 4, rays.data(), triangle_rays, min_t, searches, box_rays);
    return;
  }
#endif
  if (all_start_at(rays.data(), 4, origin.origin)) {
    prepare_shared_origin_bundle(bvh, origin, rays, min_t, triangle_rays, searches, box_rays, walks);
  } else {
    for (int r = 0; r < 4; ++r) walks[r] = prepare_ray(bvh, rays[r], min_t, triangle_rays[r], searches[r], box_rays[r]);
  }
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  if (simd_walk() && walks[0] && walks[1] && walks[2] && walks[3]) {
    detail::traverse_bundle_avx2(bvh, 4, rays.data(), triangle_rays, min_t, searches, box_rays);
    return;
  }
#endif
  for (int r = 0; r < 4; ++r)
    if (walks[r]) walk(bvh, rays[r], min_t, triangle_rays[r], searches[r], box_rays[r]);
}

// The searches of sixteen rays: one large bundle when they can take it together, else four of four
// (from_origin: whether all sixteen start at origin.origin bit for bit).
void trace_large_bundle(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, bool from_origin,
                        double min_t, Search* searches) {
  static_assert(detail::large_bundle == 16);
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  TriangleRay triangle_rays[16];
  BoxRay box_rays[16];
  if (simd_walk() && from_origin) {
    if (detail::trace_large_shared_origin_bundle_avx2(bvh, origin, rays, min_t, searches,
                                                      chosen_kernel() == TraversalKernel::avx512))
      return;
    if (detail::prepare_shared_origin_bundle_avx2(bvh, origin, 16, rays, min_t, triangle_rays, searches, box_rays)) {
      detail::traverse_bundle_avx2(bvh, 16, rays, triangle_rays, min_t, searches, box_rays);
      return;
    }
  }
#endif
  for (int first = 0; first < 16; first += 4)
    trace_bundle(bvh, origin, {rays[first], rays[first + 1], rays[first + 2], rays[first + 3]}, min_t,
                 searches + first);
}

}  // namespace

// Whether no ray of a bundle from origin.origin can hit anything in the tree at t >= min_t:
// each ray, as the real line o + t d, stays outside the tree's box for every t >= min_t.
// The box holds every hit point the exact tests can compute (the pad above), so such a
// ray's only hits are the planes'; the bundle then skips its set-up and walk.
// The test takes the bundle's hull of directions [lo, hi] axis by axis. Along an axis
// where every d > 0, a ray is within the slab for t in [N_lower / d, N_upper / d]
// (N = bound - origin), and for t in [N_upper / d, N_lower / d] where every d < 0.
// On either side of 0, N / d is monotonic in d, decreasing where N >= 0 and increasing
// where N < 0, so over the hull it is least at d = (N >= 0 ? hi : lo) and greatest at
// d = (N >= 0 ? lo : hi); rounding is monotonic too. Those bound every ray's entry from
// below and its exit from above; an axis whose hull holds 0 gives no bound. The latest
// entry past the earliest exit, over the axes, then holds for every ray.
// Each computed quotient is within 2^-51 |q| + 2^-1000 of its real value (the rounded
// N, the division, or an underflow); the margins below are far wider. A quotient that
// overflowed makes a NaN or an infinite bound there, and then nothing is culled.
bool detail::bundle_misses_tree(const BvhOrigin& origin, const Ray* rays, int count, double min_t) {
  // Only where the walk would take the rays (direction_is_sound); others go their own way.
  if (!origin.culls || !(min_t >= 0) || !(min_t <= 0x1p1000) || count < 2 || count % 2 != 0) return false;
  // The hull and sums, x and y in one SSE2 register, z in another (minpd and maxpd are
  // std::min and std::max lane by lane); rays r and r + count / 2 into separate
  // accumulators, so that the two chains overlap. count is even.
  const int half = count / 2;
  const auto xy_of = [&](int r) { return _mm_loadu_pd(rays[r].direction.data()); };
  const auto z_of = [&](int r) { return _mm_set_sd(rays[r].direction.z()); };
  __m128d low_xy = xy_of(0), high_xy = low_xy, sum_xy = low_xy, low_z = z_of(0), high_z = low_z, sum_z = low_z;
  __m128d low_xy2 = xy_of(half), high_xy2 = low_xy2, sum_xy2 = low_xy2, low_z2 = z_of(half), high_z2 = low_z2,
          sum_z2 = low_z2;
  for (int r = 1; r < half; ++r) {
    const __m128d xy = xy_of(r), z = z_of(r), xy2 = xy_of(half + r), z2 = z_of(half + r);
    low_xy = _mm_min_pd(low_xy, xy), high_xy = _mm_max_pd(high_xy, xy), sum_xy = _mm_add_pd(sum_xy, xy);
    low_z = _mm_min_sd(low_z, z), high_z = _mm_max_sd(high_z, z), sum_z = _mm_add_sd(sum_z, z);
    low_xy2 = _mm_min_pd(low_xy2, xy2), high_xy2 = _mm_max_pd(high_xy2, xy2), sum_xy2 = _mm_add_pd(sum_xy2, xy2);
    low_z2 = _mm_min_sd(low_z2, z2), high_z2 = _mm_max_sd(high_z2, z2), sum_z2 = _mm_add_sd(sum_z2, z2);
  }
  alignas(16) double lo[4], hi[4], sum[4];
  _mm_store_pd(lo, _mm_min_pd(low_xy, low_xy2));
  _mm_store_pd(hi, _mm_max_pd(high_xy, high_xy2));
  _mm_store_pd(sum, _mm_add_pd(sum_xy, sum_xy2));
  _mm_store_pd(lo + 2, _mm_min_sd(low_z, low_z2));
  _mm_store_pd(hi + 2, _mm_max_sd(high_z, high_z2));
  _mm_store_pd(sum + 2, _mm_add_sd(sum_z, sum_z2));
  // A NaN or an infinite component makes the sum NaN or infinite (min and max would pass a NaN over).
  DirectionHull hull{{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}, true};
  for (int axis = 0; axis < 3; ++axis) hull.finite = hull.finite && std::isfinite(sum[axis]);
  return bundle_misses_tree(origin, hull, min_t);
}

bool detail::bundle_misses_tree(const BvhOrigin& origin, const DirectionHull& hull, double min_t) {
  if (!origin.culls || !(min_t >= 0) || !(min_t <= 0x1p1000) || !hull.finite) return false;
  const double* lo = hull.lo;
  const double* hi = hull.hi;
  double enter = -std::numeric_limits<double>::infinity(), exit = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 3; ++axis) {
    if (!(std::max(-lo[axis], hi[axis]) <= 0x1p1000)) return false;
    if (!(lo[axis] > 0) && !(hi[axis] < 0)) continue;
    const auto least = [&](double n) { return n / (n >= 0 ? hi[axis] : lo[axis]); };
    const auto greatest = [&](double n) { return n / (n >= 0 ? lo[axis] : hi[axis]); };
    const double lower = origin.box_lower[axis], upper = origin.box_upper[axis];
    const bool up = lo[axis] > 0;
    enter = std::max(enter, least(up ? lower : upper));
    exit = std::min(exit, greatest(up ? upper : lower));
  }
  const double enter_low = enter - std::abs(enter) * 0x1p-40 - 0x1p-1000;
  const double exit_high = exit + std::abs(exit) * 0x1p-40 + 0x1p-1000;
  return enter_low > exit_high || exit_high < min_t;
}

namespace {

// The shared-origin batch for a tree with nothing in it (no boxed or loose primitives):
// only the planes, each ray tested against them as intersect_plane does (from the
// origin's precomputed numerators when the ray starts there: the same expression
// on the same operands), the nearest kept, the earlier plane on equal t (planes
// are in object order), as first_hit keeps them. No walk to set up.
void nearest_planes_from(const SceneBvh& bvh, const BvhOrigin& origin, std::span<const Ray> rays, double min_t,
                         std::span<std::optional<PreliminaryHit>> hits) {
  for (std::size_t k = 0; k < rays.size(); ++k) {
    const Ray& ray = rays[k];
    const bool from_origin = std::memcmp(ray.origin.data(), origin.origin.data(), 3 * sizeof(double)) == 0;
    double best_t = 0;
    const std::size_t best = detail::nearest_plane(bvh, origin, ray, from_origin, min_t, best_t);
    if (best == bvh.planes.size())
      hits[k] = std::nullopt;
    else
      hits[k] = PreliminaryHit{best_t, bvh.planes[best].object, -1};
  }
}

// Sixteen rays' hits and refs (from_origin: all start at origin.origin bit for bit;
// misses_tree: bundle_misses_tree said that none can hit the tree, so only the planes).
void trace_run_of_sixteen(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, bool from_origin,
                          bool misses_tree, double min_t, std::optional<PreliminaryHit>* hits, BvhTriangleRef* refs) {
  if (misses_tree) {
    nearest_planes_from(bvh, origin, std::span<const Ray>(rays, 16), min_t, std::span(hits, 16));
    std::fill_n(refs, 16, BvhTriangleRef{});
    return;
  }
  Search searches[16];
  trace_large_bundle(bvh, origin, rays, from_origin, min_t, searches);
  for (int r = 0; r < 16; ++r) hits[r] = result_of(searches[r]), refs[r] = ref_of(searches[r]);
}

}  // namespace

void detail::intersect_viewing_block(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays,
                                     const DirectionHull& hull, double min_t, std::optional<PreliminaryHit>* hits,
                                     BvhTriangleRef* refs) {
  // A tree with nothing in it leaves only the planes, as a bundle that misses the tree does.
  const bool misses_tree = (bvh.nodes.empty() && bvh.loose.empty()) || bundle_misses_tree(origin, hull, min_t);
  trace_run_of_sixteen(bvh, origin, rays, true, misses_tree, min_t, hits, refs);
}

std::array<std::optional<PreliminaryHit>, 4> intersect_scene_bvh4(const SceneBvh& bvh, const BvhOrigin& origin,
                                                                   const std::array<Ray, 4>& rays,
                                                                   double min_t) {
  Search searches[4];
  trace_bundle(bvh, origin, rays, min_t, searches);
  std::array<std::optional<PreliminaryHit>, 4> hits;
  for (int r = 0; r < 4; ++r) hits[r] = result_of(searches[r]);
  return hits;
}

void intersect_scene_bvh(const SceneBvh& bvh, const BvhOrigin& origin, std::span<const Ray> rays, double min_t,
                         std::span<std::optional<PreliminaryHit>> hits, std::span<BvhTriangleRef> refs) {
  if (hits.size() < rays.size() || refs.size() < rays.size())
    throw std::invalid_argument("intersect_scene_bvh: fewer hits or refs than rays");
  if (bvh.nodes.empty() && bvh.loose.empty()) {
    nearest_planes_from(bvh, origin, rays, min_t, hits);
    std::fill_n(refs.begin(), rays.size(), BvhTriangleRef{});
    return;
  }
  std::size_t first = 0;
  for (; first + 16 <= rays.size(); first += 16) {
    // Whether the sixteen rays start at the origin bit for bit (so that its values apply).
    const bool from_origin = all_start_at(rays.data() + first, 16, origin.origin);
    const bool misses_tree = from_origin && detail::bundle_misses_tree(origin, rays.data() + first, 16, min_t);
    trace_run_of_sixteen(bvh, origin, rays.data() + first, from_origin, misses_tree, min_t, hits.data() + first,
                         refs.data() + first);
  }
  Search searches[4];
  for (; first + 4 <= rays.size(); first += 4) {
    trace_bundle(bvh, origin, {rays[first], rays[first + 1], rays[first + 2], rays[first + 3]}, min_t, searches);
    for (int r = 0; r < 4; ++r) hits[first + r] = result_of(searches[r]), refs[first + r] = ref_of(searches[r]);
  }
  for (; first < rays.size(); ++first) hits[first] = intersect_scene_bvh(bvh, rays[first], min_t), refs[first] = {};
}

Eigen::Vector3d hit_normal(const Scene& scene, const SceneBvh& bvh, const Ray& ray, const PreliminaryHit& hit,
                           BvhTriangleRef ref) {
  if (ref.packet == nullptr) return surface_normal(scene, ray, hit);
  // The scene's corners in the listed order, from the packet: the same normal bits as
  // triangle_normal on the scene's triangle.
  const auto listed = listed_corners(bvh, ref);
  return triangle_normal(listed[0], listed[1], listed[2]);
}

namespace {

void first_hits(const Scene& scene, const SceneBvh& bvh, const BvhOrigin& origin, std::span<const Ray> rays,
                double min_t, std::span<std::optional<Hit>> hits, BvhTriangleRef* refs) {
  if (hits.size() < rays.size()) throw std::invalid_argument("first_hits_bvh: fewer hits than rays");
  // The searches a run of sixteen at a time, then the normals.
  std::array<std::optional<PreliminaryHit>, 16> found;
  std::array<BvhTriangleRef, 16> found_refs;
  BvhTriangleRef previous;  // the previous ray's triangle in the tree (packet null: none)
  for (std::size_t first = 0; first < rays.size(); first += 16) {
    const std::size_t count = std::min<std::size_t>(16, rays.size() - first);
    intersect_scene_bvh(bvh, origin, rays.subspan(first, count), min_t, found, found_refs);
    for (std::size_t r = 0; r < count; ++r) {
      const std::size_t k = first + r;
      const BvhTriangleRef ref = found_refs[r];
      if (refs) refs[k] = ref;
      if (!found[r]) {
        hits[k] = std::nullopt;
      } else if (ref.packet != nullptr && ref == previous) {
        // Neighbouring pixels often hit the same triangle: the same corners give the same
        // normal bits, so the previous ray's normal is copied rather than recomputed.
        hits[k] = Hit{found[r]->object, found[r]->triangle, found[r]->t, hits[k - 1]->normal};
      } else {
        hits[k] = Hit{found[r]->object, found[r]->triangle, found[r]->t, hit_normal(scene, bvh, rays[k], *found[r], ref)};
      }
      previous = ref;
    }
  }
}

}  // namespace

void first_hits_bvh(const Scene& scene, const SceneBvh& bvh, const BvhOrigin& origin, std::span<const Ray> rays,
                    double min_t, std::span<std::optional<Hit>> hits) {
  first_hits(scene, bvh, origin, rays, min_t, hits, nullptr);
}

void first_hits_bvh(const Scene& scene, const SceneBvh& bvh, const BvhOrigin& origin, std::span<const Ray> rays,
                    double min_t, std::span<std::optional<Hit>> hits, std::span<BvhTriangleRef> refs) {
  if (refs.size() < rays.size()) throw std::invalid_argument("first_hits_bvh: fewer refs than rays");
  first_hits(scene, bvh, origin, rays, min_t, hits, refs.data());
}

std::array<std::optional<PreliminaryHit>, 4> intersect_scene_bvh4(const SceneBvh& bvh,
                                                                   const std::array<Ray, 4>& rays,
                                                                   double min_t) {
  return intersect_scene_bvh4(bvh, make_bvh_origin(bvh, rays[0].origin), rays, min_t);
}

}  // namespace raycast
