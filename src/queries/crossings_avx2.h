#pragma once
// The crossing test's AVX2 filter (private to the library; crossings_avx2.cpp).

#include "raycast/bvh.h"
#include "raycast/crossings.h"

namespace raycast::detail {

// The lanes of a packet (bit k: lane k) whose triangle the ray may cross: every lane
// but those where cross_triangle's three edge signs are all decided by
// product_difference_sign's float filter and are not all alike, so that cross_triangle
// would return no crossing. (Only call when the CPU has AVX2; sphere lanes and unused
// lanes get a meaningless bit, so the caller tests them itself.)
unsigned crossing_candidates_avx2(const BvhPacket& packet, const CrossingRay& ray);
unsigned crossing_candidates_avx2(const BvhFloatPacket& packet, const CrossingRay& ray);

}  // namespace raycast::detail
