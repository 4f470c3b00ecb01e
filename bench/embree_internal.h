#pragma once
// What the Embree backend's files share: the scene behind the opaque handle, the
// float planes and the per-thread floating-point mode.

#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <vector>

#include <embree3/rtcore.h>
#include <xmmintrin.h>
#include <pmmintrin.h>

#include "embree_backend.h"

namespace raycast::bench {

// A plane in float, as the Embree side solves it.
struct FloatPlane {
  float point[3], normal[3];
  int object;
};

struct EmbreeScene {
  EmbreeSettings settings;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<float> spheres;                     // user geometry data: x, y, z, r per sphere
  std::vector<FloatPlane> planes;                 // in object order
  std::vector<std::array<std::uint8_t, 3>> id_colours;  // id colour of every object index
  std::atomic<long long> bytes{0};
};

inline constexpr float float_infinity = std::numeric_limits<float>::infinity();

// Embree's advice for every thread that traces: flush denormal results to zero and
// treat denormal inputs as zero. Set for the scope of one task and restored after,
// so raycast's own exact work on the same threads never runs in this mode.
class FlushDenormals {
 public:
  FlushDenormals() : saved_(_mm_getcsr()) {
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
  }
  FlushDenormals(const FlushDenormals&) = delete;
  FlushDenormals& operator=(const FlushDenormals&) = delete;
  ~FlushDenormals() { _mm_setcsr(saved_); }

 private:
  unsigned saved_;
};

// The nearest plane hit with t >= t_min of a ray from origin along direction, in
// float: t (infinity for none) and the plane's place in planes (-1 for none). On
// equal t the lower object index wins, as in raycast.
inline void nearest_plane(const std::vector<FloatPlane>& planes, const float origin[3], const float direction[3],
                          float t_min, float& best_t, int& best_plane) {
  best_t = float_infinity;
  best_plane = -1;
  for (int k = 0; k < static_cast<int>(planes.size()); ++k) {
    const FloatPlane& plane = planes[k];
    const float numerator = (plane.point[0] - origin[0]) * plane.normal[0] +
                            (plane.point[1] - origin[1]) * plane.normal[1] +
                            (plane.point[2] - origin[2]) * plane.normal[2];
    const float denominator =
        direction[0] * plane.normal[0] + direction[1] * plane.normal[1] + direction[2] * plane.normal[2];
    const float t = numerator / denominator;
    if (numerator != 0 && denominator != 0 && t >= t_min && t < best_t) best_t = t, best_plane = k;
  }
}

}  // namespace raycast::bench
