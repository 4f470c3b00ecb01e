#pragma once
// Batches of arbitrary rays, read in place from the caller's arrays (numpy's among
// them): what cast_rays and the other ray queries take, and how a long batch is
// stopped early.

#include <atomic>
#include <cstddef>
#include <stdexcept>

#include "raycast/ray.h"

namespace raycast {

// Rays k = 0 .. count - 1, each with its own parameter range [t_min, t_max].
// Ray k's values start at k * stride; a stride of 0 broadcasts one value to every
// ray (one origin for a camera or a lidar; one t range for all).
struct RayBatch {
  std::size_t count = 0;
  const double* origins = nullptr;     // x, y, z of each origin
  std::size_t origin_stride = 0;       // in doubles: 0, 3, or 6 for Open3D's rows
  const double* directions = nullptr;  // x, y, z of each direction
  std::size_t direction_stride = 3;    // in doubles: 3, or 6 for Open3D's (origin, direction) rows
  const double* t_min = nullptr;
  std::size_t t_min_stride = 0;        // 0 or 1
  const double* t_max = nullptr;
  std::size_t t_max_stride = 0;        // 0 or 1
  // When the rays are an image's pixels row by row (count = rows x image_width), the
  // fast path traces them in 4 x 4 pixel blocks, far more coherent than runs of a row;
  // 0 when they are not. The answers are the same either way.
  std::size_t image_width = 0;

  // Ray k, its origin and direction bit for bit as stored.
  Ray ray(std::size_t k) const {
    const double* o = origins + k * origin_stride;
    const double* d = directions + k * direction_stride;
    return Ray{{o[0], o[1], o[2]}, {d[0], d[1], d[2]}};
  }
  double min_t(std::size_t k) const { return t_min[k * t_min_stride]; }
  double max_t(std::size_t k) const { return t_max[k * t_max_stride]; }
};

// Set from any thread to stop a running batch query; the query then throws Cancelled
// from the thread that called it, having written only whole rays' results.
using CancelFlag = std::atomic<bool>;

// What a batch query throws when its CancelFlag was set.
struct Cancelled : std::runtime_error {
  Cancelled() : std::runtime_error("cancelled") {}
};

// Rays per unit of parallel work in the batch queries: small enough to share work
// between threads and to notice a cancel within milliseconds, large enough that
// scheduling costs nothing next to the tracing.
inline constexpr std::size_t batch_grain = 4096;

}  // namespace raycast
