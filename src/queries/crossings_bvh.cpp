// Counting and listing crossings through the scene BVH: the all-hits walk
// (bvh_walk_all.h) with the exact crossing test of crossings.cpp on every
// primitive of every leaf it visits, plus the planes and loose primitives. The
// same test on the same data as the exhaustive loop, so the same crossings.

#include <algorithm>
#include <span>

#include "bvh_walk_all.h"
#include "queries/crossings_avx2.h"
#include "raycast/crossings.h"
#include "raycast/plane.h"

namespace raycast {

namespace {

// A boxed or loose primitive's crossings within [t_min, t_max], given to emit(t, object, triangle).
template <typename Emit>
void cross_primitive(const double a[3], const double b[3], const double c[3], std::int32_t object,
                     std::int32_t triangle, const Ray& ray, const CrossingRay& crossing_ray, double t_min,
                     double t_max, const Emit& emit) {
  if (triangle == sphere_marker) {
    double t[2];
    const int n = cross_sphere(Sphere{{a[0], a[1], a[2]}, b[0]}, ray, t_min, t_max, t);
    for (int r = 0; r < n; ++r) emit(t[r], object, -1);
    return;
  }
  if (const auto t = cross_triangle(crossing_ray, a, b, c); t && *t >= t_min && *t <= t_max)
    emit(*t, object, triangle);
}

// The lanes of a packet the ray may cross: with the filter, a packet's four triangles
// are first put through the float filter of the exact signs side by side, and only
// those it cannot reject take the exact test.
template <typename Packet>
inline unsigned candidate_lanes(const Packet& packet, const CrossingRay& crossing_ray, bool filter) {
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  if (filter) return detail::crossing_candidates_avx2(packet, crossing_ray);
#endif
  (void)packet, (void)crossing_ray, (void)filter;
  return 0xfu;
}

// The crossings of the planes and loose primitives (those beside the tree) within
// [t_min, t_max], of object only_object or of all objects when it is negative.
template <typename Emit>
void for_each_unboxed_crossing(const SceneBvh& bvh, const Ray& ray, const CrossingRay& crossing_ray, double t_min,
                               double t_max, int only_object, const Emit& emit) {
  const auto wanted = [&](std::int32_t object) { return only_object < 0 || object == only_object; };
  for (const BvhPlane& plane : bvh.planes)
    if (wanted(plane.object))
      if (const auto t = intersect_plane(plane.plane, ray, t_min); t && *t <= t_max) emit(*t, plane.object, -1);
  for (const BvhPrimitive& p : bvh.loose)
    if (wanted(p.object)) cross_primitive(p.a, p.b, p.c, p.object, p.triangle, ray, crossing_ray, t_min, t_max, emit);
}

// The crossings of count packets of a leaf, likewise.
template <typename Packet, typename Emit>
void for_each_leaf_crossing(const Packet* first, std::uint32_t count, const Ray& ray, const CrossingRay& crossing_ray,
                            double t_min, double t_max, int only_object, bool filter, const Emit& emit) {
  for (std::uint32_t k = 0; k < count; ++k) {
    const Packet& packet = first[k];
    const unsigned candidates = candidate_lanes(packet, crossing_ray, filter);
    for (int lane = 0; lane < bvh_packet_width; ++lane) {
      const std::int32_t object = packet.object[lane];
      if (object < 0 || (only_object >= 0 && object != only_object)) continue;  // an unused lane, or another object
      if (!(candidates >> lane & 1) && packet.triangle[lane] != sphere_marker) continue;  // no crossing
      const BvhPrimitive p = detail::packet_lane(packet, lane);
      cross_primitive(p.a, p.b, p.c, object, p.triangle, ray, crossing_ray, t_min, t_max, emit);
    }
  }
}

// Every crossing of the ray within [t_min, t_max] (of object only_object, or of all
// objects when it is negative), unsorted.
template <typename Emit>
void for_each_bvh_crossing(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, int only_object,
                           const Emit& emit) {
  const CrossingRay crossing_ray = make_crossing_ray(ray);
  for_each_unboxed_crossing(bvh, ray, crossing_ray, t_min, t_max, only_object, emit);
  const bool filter = detail::simd_kernel_active();
  detail::walk_all(bvh, ray, t_min, t_max, [&](const auto* first, std::uint32_t count) {
    for_each_leaf_crossing(first, count, ray, crossing_ray, t_min, t_max, only_object, filter, emit);
    return false;
  });
}

}  // namespace

std::int32_t count_crossings(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max) {
  std::int32_t count = 0;
  for_each_bvh_crossing(bvh, ray, t_min, t_max, -1, [&](double, int, int) { ++count; });
  return count;
}

std::int32_t count_object_crossings(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, int object) {
  std::int32_t count = 0;
  if (object < 0) return 0;
  for_each_bvh_crossing(bvh, ray, t_min, t_max, object, [&](double, int, int) { ++count; });
  return count;
}

void count_crossings(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> t_min,
                     std::span<const double> t_max, int only_object, std::int32_t* counts) {
  // Trees that fit in a core's L2 cache: one walk at a time, which does not wait for
  // memory. Bigger ones: interleaved walks, a chunk of rays at a time.
  if (!detail::walks_wait_for_memory(bvh)) {
    for (std::size_t k = 0; k < rays.size(); ++k)
      counts[k] = only_object < 0 ? count_crossings(bvh, rays[k], t_min[k], t_max[k])
                                  : count_object_crossings(bvh, rays[k], t_min[k], t_max[k], only_object);
    return;
  }
  const bool filter = detail::simd_kernel_active();
  constexpr std::size_t chunk = 128;
  CrossingRay crossing_rays[chunk];
  for (std::size_t first = 0; first < rays.size(); first += chunk) {
    const int n = static_cast<int>(std::min(chunk, rays.size() - first));
    const Ray* chunk_rays = rays.data() + first;
    const double* low = t_min.data() + first;
    const double* high = t_max.data() + first;
    std::int32_t* out = counts + first;
    for (int r = 0; r < n; ++r) {
      crossing_rays[r] = make_crossing_ray(chunk_rays[r]);
      out[r] = 0;
      if (!(low[r] <= high[r])) continue;
      for_each_unboxed_crossing(bvh, chunk_rays[r], crossing_rays[r], low[r], high[r], only_object,
                                [&](double, int, int) { ++out[r]; });
    }
    detail::walk_all_interleaved(bvh, n, chunk_rays, low, high, [&](int r, const auto* leaf, std::uint32_t count) {
      for_each_leaf_crossing(leaf, count, chunk_rays[r], crossing_rays[r], low[r], high[r], only_object, filter,
                             [&](double, int, int) { ++out[r]; });
      return false;
    });
  }
}

void list_crossings(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, std::vector<Crossing>& out) {
  const std::size_t first = out.size();
  for_each_bvh_crossing(bvh, ray, t_min, t_max, -1,
                        [&](double t, int object, int triangle) { out.push_back({t, object, triangle}); });
  std::sort(out.begin() + static_cast<std::ptrdiff_t>(first), out.end(), crossing_before);
}

}  // namespace raycast
