// The crossing test's first step on a packet's four triangles at once, in AVX2 lanes:
// which triangles the exact test (cross_triangle) can be skipped for. This file alone
// is compiled with -mavx2; it is called only on CPUs that report AVX2.

#include "queries/crossings_avx2.h"

#include <immintrin.h>

#include "bvh/packet_lanes_avx2.h"

namespace raycast::detail {

namespace {

// A packet's corners sheared by the ray, four lanes at once: shear()'s operations in
// crossings.cpp on the same operands (no FMA), so each lane holds its exact values.
struct ShearedCorner {
  __m256d x, y;
};

template <typename Corner>
ShearedCorner shear_corner(const Corner (&corner)[3][bvh_packet_width], const CrossingRay& r) {
  const __m256d rel_x = _mm256_sub_pd(load_lanes(corner[r.kx]), _mm256_set1_pd(r.origin[r.kx]));
  const __m256d rel_y = _mm256_sub_pd(load_lanes(corner[r.ky]), _mm256_set1_pd(r.origin[r.ky]));
  const __m256d rel_z = _mm256_sub_pd(load_lanes(corner[r.kz]), _mm256_set1_pd(r.origin[r.kz]));
  return {_mm256_sub_pd(rel_x, _mm256_mul_pd(_mm256_set1_pd(r.shear_x), rel_z)),
          _mm256_sub_pd(rel_y, _mm256_mul_pd(_mm256_set1_pd(r.shear_y), rel_z))};
}

// The edge function q.x p.y - q.y p.x of edge p -> q where product_difference_sign's
// filter decides its sign (the same products, difference, bound and test): the lanes
// where that sign is certainly positive and those where it is certainly negative.
void decided_edge_signs(const ShearedCorner& p, const ShearedCorner& q, __m256d& positive, __m256d& negative) {
  const __m256d sign_bit = _mm256_set1_pd(-0.0);
  const __m256d first = _mm256_mul_pd(q.x, p.y), second = _mm256_mul_pd(q.y, p.x);
  const __m256d difference = _mm256_sub_pd(first, second);
  const __m256d magnitude = _mm256_add_pd(_mm256_andnot_pd(sign_bit, first), _mm256_andnot_pd(sign_bit, second));
  const __m256d decided = _mm256_and_pd(
      _mm256_cmp_pd(_mm256_andnot_pd(sign_bit, difference), _mm256_mul_pd(_mm256_set1_pd(0x1p-51), magnitude), _CMP_GT_OQ),
      _mm256_cmp_pd(magnitude, _mm256_set1_pd(0x1p-960), _CMP_GE_OQ));
  const __m256d zero = _mm256_setzero_pd();
  positive = _mm256_and_pd(decided, _mm256_cmp_pd(difference, zero, _CMP_GT_OQ));
  negative = _mm256_and_pd(decided, _mm256_cmp_pd(difference, zero, _CMP_LT_OQ));
}

template <typename Packet>
unsigned crossing_candidates(const Packet& packet, const CrossingRay& ray) {
  const ShearedCorner a = shear_corner(packet.a, ray), b = shear_corner(packet.b, ray), c = shear_corner(packet.c, ray);
  // cross_triangle's U (edge b -> c), V (c -> a) and W (a -> b).
  __m256d u_positive, u_negative, v_positive, v_negative, w_positive, w_negative;
  decided_edge_signs(b, c, u_positive, u_negative);
  decided_edge_signs(c, a, v_positive, v_negative);
  decided_edge_signs(a, b, w_positive, w_negative);
  // Rejected where all three signs are decided and not all alike: there cross_triangle's
  // exact signs are these, and it returns no crossing.
  const __m256d all_decided = _mm256_and_pd(_mm256_and_pd(_mm256_or_pd(u_positive, u_negative),
                                                          _mm256_or_pd(v_positive, v_negative)),
                                            _mm256_or_pd(w_positive, w_negative));
  const __m256d some_positive = _mm256_or_pd(_mm256_or_pd(u_positive, v_positive), w_positive);
  const __m256d some_negative = _mm256_or_pd(_mm256_or_pd(u_negative, v_negative), w_negative);
  const __m256d rejected = _mm256_and_pd(all_decided, _mm256_and_pd(some_positive, some_negative));
  return ~static_cast<unsigned>(_mm256_movemask_pd(rejected)) & 0xf;
}

}  // namespace

unsigned crossing_candidates_avx2(const BvhPacket& packet, const CrossingRay& ray) {
  return crossing_candidates(packet, ray);
}
unsigned crossing_candidates_avx2(const BvhFloatPacket& packet, const CrossingRay& ray) {
  return crossing_candidates(packet, ray);
}

}  // namespace raycast::detail
