#pragma once
// Loading a packet's corner coordinates into AVX2 lanes, for the kernel files built
// with -mavx2 or -mavx512f (private to the library).

#include <immintrin.h>

namespace raycast::detail {
// Internal linkage: each kernel file gets its own copy, built for its instruction set.
namespace {

// Four lanes of corner coordinates as doubles: loaded, or widened from floats, which
// is exact (a float packet's tests read the same doubles as a double packet's).
inline __m256d load_lanes(const double* x) { return _mm256_load_pd(x); }
inline __m256d load_lanes(const float* x) { return _mm256_cvtps_pd(_mm_load_ps(x)); }

}  // namespace
}  // namespace raycast::detail
