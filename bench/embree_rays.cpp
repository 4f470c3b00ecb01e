// Arbitrary (incoherent) rays through Embree: one at a time with rtcIntersect1, or
// sixteen consecutive rays per rtcIntersect16 with the default (incoherent) context.

#include <algorithm>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "embree_internal.h"

namespace raycast::bench {

namespace {

// Rays per task: enough work to hide scheduling, a multiple of the packet size.
constexpr std::size_t rays_per_task = 4096;

struct RayOutput {
  EmbreePlanes when;
  std::span<int> objects;
  std::span<float> t;

  // Embree's hit or the nearest plane's, as in the renders.
  void store(const EmbreeScene& e, std::size_t k, unsigned geometry, float embree_t, float plane_t, int plane,
             const float* origin, const float* direction) const {
    if (when == EmbreePlanes::after) nearest_plane(e.planes, origin, direction, 0.0f, plane_t, plane);
    const int plane_object = plane < 0 ? -1 : e.planes[plane].object;
    if (geometry != RTC_INVALID_GEOMETRY_ID &&
        (embree_t < plane_t || (embree_t == plane_t && static_cast<int>(geometry) < plane_object))) {
      objects[k] = static_cast<int>(geometry), t[k] = embree_t;
    } else {
      objects[k] = plane_object, t[k] = plane_t;
    }
  }
};

}  // namespace

void intersect_embree(const EmbreeScene& e, const RaySet& set, const EmbreeTrace& trace, std::span<int> objects,
                      std::span<float> t) {
  const EmbreeMode mode = trace.mode;
  const std::size_t count = set.rays.size();
  if (objects.size() < count || t.size() < count) throw std::invalid_argument("intersect_embree: outputs too short");
  if (mode != EmbreeMode::single && mode != EmbreeMode::packet16_incoherent)
    throw std::invalid_argument("intersect_embree: arbitrary rays take rtcIntersect1 or incoherent rtcIntersect16");
  const RayOutput out{trace.planes, objects, t};
  const float* origins = set.origins.data();
  const float* directions = set.directions.data();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, rays_per_task), [&](const tbb::blocked_range<std::size_t>& range) {
    const FlushDenormals flush;
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);  // incoherent: the default
    const bool before = trace.planes == EmbreePlanes::before;
    if (mode == EmbreeMode::single) {
      for (std::size_t k = range.begin(); k != range.end(); ++k) {
        const float* o = origins + 3 * k;
        const float* d = directions + 3 * k;
        float plane_t = float_infinity;
        int plane = -1;
        if (before) nearest_plane(e.planes, o, d, 0.0f, plane_t, plane);
        RTCRayHit r;
        r.ray.org_x = o[0], r.ray.org_y = o[1], r.ray.org_z = o[2];
        r.ray.dir_x = d[0], r.ray.dir_y = d[1], r.ray.dir_z = d[2];
        r.ray.tnear = 0;
        r.ray.tfar = plane_t;
        r.ray.time = 0;
        r.ray.mask = ~0u;
        r.ray.id = 0;
        r.ray.flags = 0;
        r.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        r.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(e.scene, &context, &r);
        out.store(e, k, r.hit.geomID, r.ray.tfar, plane_t, plane, o, d);
      }
      return;
    }
    for (std::size_t first = range.begin(); first < range.end(); first += 16) {
      alignas(64) RTCRayHit16 packet;
      alignas(64) int valid[16];
      float plane_t[16];
      int plane[16];
      for (std::size_t lane = 0; lane < 16; ++lane) {
        const std::size_t k = std::min(first + lane, range.end() - 1);
        valid[lane] = first + lane < range.end() ? -1 : 0;
        const float* o = origins + 3 * k;
        const float* d = directions + 3 * k;
        plane_t[lane] = float_infinity, plane[lane] = -1;
        if (before) nearest_plane(e.planes, o, d, 0.0f, plane_t[lane], plane[lane]);
        packet.ray.org_x[lane] = o[0], packet.ray.org_y[lane] = o[1], packet.ray.org_z[lane] = o[2];
        packet.ray.dir_x[lane] = d[0], packet.ray.dir_y[lane] = d[1], packet.ray.dir_z[lane] = d[2];
        packet.ray.tnear[lane] = 0;
        packet.ray.tfar[lane] = plane_t[lane];
        packet.ray.time[lane] = 0;
        packet.ray.mask[lane] = ~0u;
        packet.ray.id[lane] = 0;
        packet.ray.flags[lane] = 0;
        packet.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
        packet.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, e.scene, &context, &packet);
      for (std::size_t lane = 0; lane < 16 && first + lane < range.end(); ++lane)
        out.store(e, first + lane, packet.hit.geomID[lane], packet.ray.tfar[lane], plane_t[lane], plane[lane],
                  origins + 3 * (first + lane), directions + 3 * (first + lane));
    }
  });
}

}  // namespace raycast::bench
