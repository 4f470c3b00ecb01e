// The any-hit test: the all-hits walk (bvh_walk_all.h) with first_hit's own
// inclusive tests (the fast path's copies in bvh_leaf.h, bit for bit those of
// intersect_triangle and intersect_sphere), stopped at the first hit in range.
// A hit in [t_min, t_max] exists exactly when first_hit's answer, the nearest hit
// at or after t_min, is in range: for a sphere, each primitive's answer is already
// its nearest root at or after t_min, as first_hit asks it.

#include "bvh_walk_all.h"
#include "raycast/plane.h"
#include "raycast/ray_queries.h"

namespace raycast {

bool occluded(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max) {
  const auto in_range = [&](double t) { return t >= t_min && t <= t_max; };  // false for NaN (a miss)
  for (const BvhPlane& plane : bvh.planes)
    if (const auto t = intersect_plane(plane.plane, ray, t_min); t && *t <= t_max) return true;
  detail::TriangleRay triangle_ray;
  detail::make_triangle_ray(ray, triangle_ray);
  for (const BvhPrimitive& p : bvh.loose)
    if (in_range(detail::leaf_primitive_t(p, ray, triangle_ray, t_min))) return true;
  return detail::walk_all(bvh, ray, t_min, t_max, [&](const BvhPacket* first, std::uint32_t count) {
    for (std::uint32_t k = 0; k < count; ++k)
      for (int lane = 0; lane < bvh_packet_width; ++lane) {
        if (first[k].object[lane] < 0) continue;  // unused lane
        if (in_range(detail::leaf_primitive_t(detail::packet_lane(first[k], lane), ray, triangle_ray, t_min)))
          return true;
      }
    return false;
  });
}

}  // namespace raycast
