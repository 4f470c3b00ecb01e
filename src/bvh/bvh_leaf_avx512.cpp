// The leaf test of a sixteen-ray bundle that shares its origin and axis order, ray
// by ray in AVX-512 lanes: eight rays against one triangle per register. This file
// alone is compiled with -mavx512f; it is called only on CPUs that report AVX-512F.
//
// Each lane computes leaf_triangle_t's double operations on the same operands in the
// same order (the relative corners are the shared-origin subtraction the AVX2 leaf
// test makes once per packet; the shears are the ray's own), with no FMA contraction,
// so each (ray, triangle) pair gets the same t bits and the same verdict as
// test_relative gives it. Ray-major pays when most of a bundle's rays reach a leaf:
// sixteen rays take two registers per triangle, where the AVX2 test takes one
// register of four triangles per live ray.

#include <immintrin.h>

#include <limits>
#include <type_traits>

#include "bvh_traverse_kernel.h"
#include "packet_lanes_avx2.h"

namespace raycast::detail {

namespace {

template <typename Packet>
void test_shared_corner_leaf(const Packet* first, std::uint32_t count, unsigned active, const SharedCornerRays& rays,
                             Search* searches) {
  constexpr int groups = large_bundle / 8;
  const TriangleRay& shared = *rays.shared;
  const int kx = shared.kx, ky = shared.ky, kz = shared.kz;
  const __m512d zero = _mm512_setzero_pd(), min_t = _mm512_set1_pd(rays.min_t);
  __m512d shear_x[groups], shear_y[groups], shear_z[groups], best[groups];
  __mmask8 live[groups];
  // Each ray's best t so far (+inf before its first hit): a pair whose t is above it
  // cannot win (a tie can, on a lower object or triangle), so only the others are offered.
  alignas(64) double best_t[large_bundle];
  for (int r = 0; r < large_bundle; ++r)
    best_t[r] = searches[r].found ? searches[r].best_t : std::numeric_limits<double>::infinity();
  for (int g = 0; g < groups; ++g) {
    shear_x[g] = _mm512_load_pd(rays.shear_x + 8 * g);
    shear_y[g] = _mm512_load_pd(rays.shear_y + 8 * g);
    shear_z[g] = _mm512_load_pd(rays.shear_z + 8 * g);
    best[g] = _mm512_load_pd(best_t + 8 * g);
    live[g] = static_cast<__mmask8>(active >> (8 * g));
  }
  const __m256d origin_x = _mm256_set1_pd(shared.origin[kx]), origin_y = _mm256_set1_pd(shared.origin[ky]),
                origin_z = _mm256_set1_pd(shared.origin[kz]);
  for (std::uint32_t k = 0; k < count; ++k) {
    const Packet& p = first[k];
    // The packet's corners relative to the shared origin, in the shared axis order:
    // a - origin per coordinate, four triangles at once, then one lane at a time broadcast.
    alignas(32) double relative[9][bvh_packet_width];
    using Corner = std::remove_cvref_t<decltype(p.a[0][0])>;
    const Corner* const coordinates[9] = {p.a[kx], p.a[ky], p.a[kz], p.b[kx], p.b[ky], p.b[kz], p.c[kx], p.c[ky], p.c[kz]};
    const __m256d origins[3] = {origin_x, origin_y, origin_z};
    for (int c = 0; c < 9; ++c) _mm256_store_pd(relative[c], _mm256_sub_pd(load_lanes(coordinates[c]), origins[c % 3]));
    for (int lane = 0; lane < bvh_packet_width; ++lane) {
      if (p.object[lane] < 0) continue;  // an unused lane: no ray hits it
      const __m512d a_kx = _mm512_set1_pd(relative[0][lane]), a_ky = _mm512_set1_pd(relative[1][lane]),
                    a_kz = _mm512_set1_pd(relative[2][lane]), b_kx = _mm512_set1_pd(relative[3][lane]),
                    b_ky = _mm512_set1_pd(relative[4][lane]), b_kz = _mm512_set1_pd(relative[5][lane]),
                    c_kx = _mm512_set1_pd(relative[6][lane]), c_ky = _mm512_set1_pd(relative[7][lane]),
                    c_kz = _mm512_set1_pd(relative[8][lane]);
      for (int g = 0; g < groups; ++g) {
        if (live[g] == 0) continue;
        const __m512d ax = _mm512_sub_pd(a_kx, _mm512_mul_pd(shear_x[g], a_kz));
        const __m512d ay = _mm512_sub_pd(a_ky, _mm512_mul_pd(shear_y[g], a_kz));
        const __m512d bx = _mm512_sub_pd(b_kx, _mm512_mul_pd(shear_x[g], b_kz));
        const __m512d by = _mm512_sub_pd(b_ky, _mm512_mul_pd(shear_y[g], b_kz));
        const __m512d cx = _mm512_sub_pd(c_kx, _mm512_mul_pd(shear_x[g], c_kz));
        const __m512d cy = _mm512_sub_pd(c_ky, _mm512_mul_pd(shear_y[g], c_kz));
        const __m512d u = _mm512_sub_pd(_mm512_mul_pd(cx, by), _mm512_mul_pd(cy, bx));
        const __m512d v = _mm512_sub_pd(_mm512_mul_pd(ax, cy), _mm512_mul_pd(ay, cx));
        const __m512d w = _mm512_sub_pd(_mm512_mul_pd(bx, ay), _mm512_mul_pd(by, ax));
        // leaf_triangle_t rejects mixed signs, (u < 0 || v < 0 || w < 0) && (u > 0 || v > 0
        // || w > 0), and a zero determinant: what survives has its least of u, v, w >= 0 or
        // its greatest <= 0. (A NaN in u, v or w, which the min and max may drop, makes the
        // determinant NaN and so t NaN, which fails t >= min_t: rejected either way.)
        // (The zero-masked forms with every lane on are vminpd / vmaxpd themselves; GCC 12
        // warns that the plain forms read an undefined register.)
        const __m512d least = _mm512_maskz_min_pd(0xff, u, _mm512_maskz_min_pd(0xff, v, w));
        const __m512d greatest = _mm512_maskz_max_pd(0xff, u, _mm512_maskz_max_pd(0xff, v, w));
        const __m512d determinant = _mm512_add_pd(_mm512_add_pd(u, v), w);
        const __mmask8 one_sign = _mm512_mask_cmp_pd_mask(live[g], least, zero, _CMP_GE_OQ) |
                                  _mm512_mask_cmp_pd_mask(live[g], greatest, zero, _CMP_LE_OQ);
        const __mmask8 inside = _mm512_mask_cmp_pd_mask(one_sign, determinant, zero, _CMP_NEQ_UQ);
        if (inside == 0) continue;
        const __m512d t_scaled = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(u, _mm512_mul_pd(shear_z[g], a_kz)), _mm512_mul_pd(v, _mm512_mul_pd(shear_z[g], b_kz))),
            _mm512_mul_pd(w, _mm512_mul_pd(shear_z[g], c_kz)));
        const __m512d t = _mm512_div_pd(t_scaled, determinant);
        unsigned accepted = _mm512_mask_cmp_pd_mask(_mm512_mask_cmp_pd_mask(inside, t, min_t, _CMP_GE_OQ), t, best[g], _CMP_LE_OQ);
        if (accepted == 0) continue;
        alignas(64) double ts[8];
        _mm512_store_pd(ts, t);
        while (accepted != 0) {
          const int r = __builtin_ctz(accepted);
          accepted &= accepted - 1;
          Search& search = searches[8 * g + r];
          offer(search, ts[r], p.object[lane], p.triangle[lane], &p, lane);
          best_t[8 * g + r] = search.best_t;
        }
        best[g] = _mm512_load_pd(best_t + 8 * g);
      }
    }
  }
}

}  // namespace

void test_shared_corner_leaf_avx512(const BvhPacket* first, std::uint32_t count, unsigned active,
                                    const SharedCornerRays& rays, Search* searches) {
  test_shared_corner_leaf(first, count, active, rays, searches);
}
void test_shared_corner_leaf_avx512(const BvhFloatPacket* first, std::uint32_t count, unsigned active,
                                    const SharedCornerRays& rays, Search* searches) {
  test_shared_corner_leaf(first, count, active, rays, searches);
}

}  // namespace raycast::detail
