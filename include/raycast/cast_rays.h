#pragma once
// First hits of a batch of arbitrary rays, written into the caller's arrays: the
// query behind the Python package's Scene.cast_rays.

#include <cstdint>

#include "raycast/bvh.h"
#include "raycast/ray_batch.h"
#include "raycast/render.h"
#include "raycast/scene.h"

namespace raycast {

// Where cast_rays writes ray k's result (arrays of batch.count entries each).
struct HitArrays {
  double* t = nullptr;               // the hit's t; +inf on a miss
  std::int32_t* object = nullptr;    // object index; -1 on a miss
  std::int32_t* primitive = nullptr; // triangle index within a mesh; -1 otherwise
  double* uv = nullptr;              // 2 per ray: barycentrics (u, v) of a triangle hit, else (0, 0)
  double* normal = nullptr;          // 3 per ray: unit normal as the object defines it, else (0, 0, 0)
};

// Throws std::invalid_argument, naming the argument and the first bad ray, when
// a batch holds a ray the queries cannot answer exactly: a non-finite or huge
// (over max_coordinate) origin or direction component, a zero direction, a NaN
// t bound or t_min > t_max. Every batch query but cast_rays (which checks its rays
// itself) assumes a checked batch.
void check_ray_batch(const RayBatch& batch);

// For each ray k, its first hit with t_min(k) <= t <= t_max(k): the nearest hit at or
// after t_min(k), the same object, primitive, t bits and normal bits as
// first_hit(scene, ray, t_min(k)) returns, kept when its t is at most t_max(k). The
// fast path (bvh, built from scene) does the work, or with Accelerator::exhaustive
// the exact path itself, first_hit; in parallel (oneTBB), and rays that share an
// origin go through the BVH sixteen at a time. Stops with Cancelled when *cancel is
// set. The results do not depend on the number of threads. Throws what
// check_ray_batch throws for a batch that fails it (each range of rays is checked as it
// is traced, which saves a pass over the rays); out then holds unfinished results.
void cast_rays(const Scene& scene, const SceneBvh& bvh, const RayBatch& batch, const HitArrays& out,
               const CancelFlag* cancel = nullptr, Accelerator accelerator = Accelerator::bvh);

}  // namespace raycast
