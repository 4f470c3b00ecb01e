// The walk of sixteen viewing rays built for AVX-512F: bvh_bundle_walk.h's bundle walk
// with the sixteen rays' values in one register (BundleLanes<16>) where the AVX2 build
// holds them in two, and the AVX-512 leaf test. This file alone is compiled with
// -mavx512f; bvh_traverse.cpp calls it only on CPUs that report AVX-512F.

// GCC 12's AVX-512 intrinsics pass an undefined register as the merge operand of their
// unmasked forms (casts, shuffles, extracts), which -Wmaybe-uninitialized flags once
// they are inlined (GCC bug 105593, fixed in GCC 13): a false positive here.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include "bvh_bundle_walk.h"

namespace raycast::detail {

bool trace_large_shared_origin_bundle_avx512(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays,
                                             double min_t, Search* searches) {
  return trace_large_shared_origin_bundle(bvh, origin, rays, min_t, searches, true);
}

}  // namespace raycast::detail
