// Counting and listing crossings through the scene BVH: the all-hits walk
// (bvh_walk_all.h) with the exact crossing test of crossings.cpp on every
// primitive of every leaf it visits, plus the planes and loose primitives. The
// same test on the same data as the exhaustive loop, so the same crossings.

#include <algorithm>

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

// Every crossing of the ray within [t_min, t_max] (of object only_object, or of all
// objects when it is negative), unsorted.
template <typename Emit>
void for_each_bvh_crossing(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, int only_object,
                           const Emit& emit) {
  const auto wanted = [&](std::int32_t object) { return only_object < 0 || object == only_object; };
  for (const BvhPlane& plane : bvh.planes)
    if (wanted(plane.object))
      if (const auto t = intersect_plane(plane.plane, ray, t_min); t && *t <= t_max) emit(*t, plane.object, -1);
  const CrossingRay crossing_ray = make_crossing_ray(ray);
  for (const BvhPrimitive& p : bvh.loose)
    if (wanted(p.object)) cross_primitive(p.a, p.b, p.c, p.object, p.triangle, ray, crossing_ray, t_min, t_max, emit);
  // With AVX2, a packet's four triangles are first put through the float filter of
  // the exact signs side by side, and only those it cannot reject take the exact test.
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  const bool filter = detail::active_traversal_kernel() != detail::TraversalKernel::generic;
  const auto candidate_lanes = [&](const BvhPacket& packet) {
    return filter ? detail::crossing_candidates_avx2(packet, crossing_ray) : 0xfu;
  };
#else
  const auto candidate_lanes = [](const BvhPacket&) { return 0xfu; };
#endif
  detail::walk_all(bvh, ray, t_min, t_max, [&](const BvhPacket* first, std::uint32_t count) {
    for (std::uint32_t k = 0; k < count; ++k) {
      const BvhPacket& packet = first[k];
      const unsigned candidates = candidate_lanes(packet);
      for (int lane = 0; lane < bvh_packet_width; ++lane) {
        const std::int32_t object = packet.object[lane];
        if (object < 0 || !wanted(object)) continue;  // an unused lane, or another object
        if (!(candidates >> lane & 1) && packet.triangle[lane] != sphere_marker) continue;  // no crossing
        const double a[3] = {packet.a[0][lane], packet.a[1][lane], packet.a[2][lane]};
        const double b[3] = {packet.b[0][lane], packet.b[1][lane], packet.b[2][lane]};
        const double c[3] = {packet.c[0][lane], packet.c[1][lane], packet.c[2][lane]};
        cross_primitive(a, b, c, object, packet.triangle[lane], ray, crossing_ray, t_min, t_max, emit);
      }
    }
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

void list_crossings(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, std::vector<Crossing>& out) {
  const std::size_t first = out.size();
  for_each_bvh_crossing(bvh, ray, t_min, t_max, -1,
                        [&](double t, int object, int triangle) { out.push_back({t, object, triangle}); });
  std::sort(out.begin() + static_cast<std::ptrdiff_t>(first), out.end(), crossing_before);
}

}  // namespace raycast
