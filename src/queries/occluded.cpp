// The any-hit test: the all-hits walk (bvh_walk_all.h) with first_hit's own
// inclusive tests (the fast path's copies in bvh_leaf.h, bit for bit those of
// intersect_triangle and intersect_sphere), stopped at the first hit in range.
// A hit in [t_min, t_max] exists exactly when first_hit's answer, the nearest hit
// at or after t_min, is in range: for a sphere, each primitive's answer is already
// its nearest root at or after t_min, as first_hit asks it.

#include <algorithm>
#include <limits>

#include "bvh_walk_all.h"
#include "raycast/plane.h"
#include "raycast/ray_queries.h"

namespace raycast {

namespace {

bool in_range(double t, double t_min, double t_max) { return t >= t_min && t <= t_max; }  // false for NaN (a miss)

// Whether the ray hits a plane in range.
bool occluded_by_plane(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max) {
  for (const BvhPlane& plane : bvh.planes)
    if (const auto t = intersect_plane(plane.plane, ray, t_min); t && *t <= t_max) return true;
  return false;
}

// Whether the ray hits a loose primitive (bounded, but beside the tree) in range.
bool occluded_by_loose(const SceneBvh& bvh, const Ray& ray, const detail::TriangleRay& triangle_ray, double t_min,
                       double t_max) {
  for (const BvhPrimitive& p : bvh.loose)
    if (in_range(detail::leaf_primitive_t(p, ray, triangle_ray, t_min), t_min, t_max)) return true;
  return false;
}

// Whether the ray hits a primitive of count packets in range. With AVX2 a packet's
// four triangles take the exact test side by side (the same t bits), spheres their own.
template <typename Packet>
bool occluded_in_leaf(const Packet* first, std::uint32_t count, const Ray& ray,
                      const detail::TriangleRay& triangle_ray, double t_min, double t_max, bool simd) {
  for (std::uint32_t k = 0; k < count; ++k) {
    const Packet& packet = first[k];
#ifdef RAYCAST_HAVE_SIMD_KERNELS
    if (simd) {
      unsigned spheres = 0;
      for (int lane = 0; lane < bvh_packet_width; ++lane) spheres |= unsigned{packet.triangle[lane] == sphere_marker} << lane;
      if (detail::packet_hits_within_avx2(packet, ray, triangle_ray, t_min, t_max) & ~spheres) return true;
      for (; spheres != 0; spheres &= spheres - 1) {
        const int lane = __builtin_ctz(spheres);
        if (in_range(detail::leaf_primitive_t(detail::packet_lane(packet, lane), ray, triangle_ray, t_min), t_min, t_max))
          return true;
      }
      continue;
    }
#endif
    (void)simd;
    for (int lane = 0; lane < bvh_packet_width; ++lane) {
      if (packet.object[lane] < 0) continue;  // unused lane
      if (in_range(detail::leaf_primitive_t(detail::packet_lane(packet, lane), ray, triangle_ray, t_min), t_min, t_max))
        return true;
    }
  }
  return false;
}

}  // namespace

bool occluded(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max) {
  if (occluded_by_plane(bvh, ray, t_min, t_max)) return true;  // before the triangle set-up's divisions
  const detail::TriangleRay triangle_ray = detail::make_triangle_ray(ray);
  if (occluded_by_loose(bvh, ray, triangle_ray, t_min, t_max)) return true;
  const bool simd = detail::simd_kernel_active();
  return detail::walk_all(bvh, ray, t_min, t_max, [&](const auto* first, std::uint32_t count) {
    return occluded_in_leaf(first, count, ray, triangle_ray, t_min, t_max, simd);
  });
}

void occluded(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> t_min,
              std::span<const double> t_max, std::uint8_t* out) {
  // Trees that fit in a core's L2 cache: one walk at a time (as count_crossings).
  if (!detail::walks_wait_for_memory(bvh)) {
    for (std::size_t k = 0; k < rays.size(); ++k) out[k] = occluded(bvh, rays[k], t_min[k], t_max[k]);
    return;
  }
  const bool simd = detail::simd_kernel_active();
  constexpr std::size_t chunk = 128;
  detail::TriangleRay triangle_rays[chunk];
  double walk_max_t[chunk];
  for (std::size_t first = 0; first < rays.size(); first += chunk) {
    const int n = static_cast<int>(std::min(chunk, rays.size() - first));
    const Ray* chunk_rays = rays.data() + first;
    const double* low = t_min.data() + first;
    std::uint8_t* hit = out + first;
    for (int r = 0; r < n; ++r) {
      const double high = t_max[first + static_cast<std::size_t>(r)];
      hit[r] = occluded_by_plane(bvh, chunk_rays[r], low[r], high);  // before the triangle set-up's divisions
      if (!hit[r]) {
        detail::make_triangle_ray(chunk_rays[r], triangle_rays[r]);
        hit[r] = occluded_by_loose(bvh, chunk_rays[r], triangle_rays[r], low[r], high);
      }
      // A ray already occluded needs no walk: an empty range (NaN) skips it.
      walk_max_t[r] = hit[r] ? std::numeric_limits<double>::quiet_NaN() : high;
    }
    detail::walk_all_interleaved(bvh, n, chunk_rays, low, walk_max_t, [&](int r, const auto* leaf, std::uint32_t count) {
      if (!occluded_in_leaf(leaf, count, chunk_rays[r], triangle_rays[r], low[r], walk_max_t[r], simd)) return false;
      hit[r] = 1;
      return true;
    });
  }
}

}  // namespace raycast
