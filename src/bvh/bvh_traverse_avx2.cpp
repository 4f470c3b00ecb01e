// The BVH walk with AVX2 box tests: one 8-wide slab test per node (its parts are in
// bvh_bundle_walk.h). This file alone is compiled with -mavx2; bvh_traverse.cpp calls
// it only on CPUs that have AVX2.

#include <immintrin.h>

#include <optional>
#include <vector>

#include "bvh_bundle_walk.h"

namespace raycast::detail {

void traverse_avx2(const SceneBvh& bvh, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                   Search& search, const BoxRay& box_ray) {
  traverse_with(bvh, search, Avx2BoxTest(box_ray), Avx2LeafTest(ray, triangle_ray, min_t, search));
}

void traverse_interleaved_avx2(const SceneBvh& bvh, int count, const Ray* rays, const TriangleRay* triangle_rays,
                               const double* min_t, Search* searches, const BoxRay* box_rays) {
  // Each ray's walk is traverse_with's, cut where it moves to an inner node: the node is
  // asked for (prefetched) and the next ray takes its turn, so that the waits of several
  // rays for memory overlap. Each ray visits the same nodes in the same order as alone.
  const std::size_t capacity = static_cast<std::size_t>(bvh.max_depth) * (bvh_width - 1) + 1;
  thread_local std::vector<StackEntry> stack_storage;
  if (stack_storage.size() < capacity * interleaved_rays) stack_storage.resize(capacity * interleaved_rays);
  struct Walk {
    StackEntry* stack;
    int size;
    std::int32_t node;  // the inner node to open next
  };
  Walk walks[interleaved_rays];
  int live[interleaved_rays];
  int live_count = 0;
  const BvhNode* nodes = bvh.nodes.data();
  const BvhPacket* packets = bvh.packets.data();
  for (int r = 0; r < count; ++r) {
    walks[r] = {stack_storage.data() + capacity * static_cast<std::size_t>(r), 0, 0};
    live[live_count++] = r;
  }
  prefetch_child(nodes, packets, 0, 0);
  while (live_count > 0) {
    for (int k = 0; k < live_count;) {
      const int r = live[k];
      Walk& w = walks[r];
      Search& search = searches[r];
      const Avx2LeafTest leaf_test(rays[r], triangle_rays[r], min_t[r], search);
      // Open the node: push the live children sorted by entry, nearest on top.
      alignas(32) float entries[bvh_width];
      const BvhNode& current = nodes[w.node];
      const unsigned mask = Avx2BoxTest(box_rays[r])(current, search.best_threshold, entries);
      push_live_children(current, mask, entries, w.stack, w.size, nodes, packets);
      // Take the nearest waiting child still alive; leaves are tested at once.
      bool moved = false;
      while (w.size > 0) {
        const StackEntry next = w.stack[--w.size];
        if (next.entry > search.best_threshold * alive_factor) continue;
        if (next.count != 0) {
          leaf_test(packets + next.child, next.count);
          continue;
        }
        w.node = next.child;
        moved = true;
        break;
      }
      if (moved) {
        ++k;
      } else {
        live[k] = live[--live_count];  // finished: its place goes to the last live ray
      }
    }
  }
}


namespace {

// The four lanes' all-ones / all-zeros 64-bit masks as 32-bit masks.
__m128i narrow_mask(__m256d mask) {
  return _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(mask), _mm256_setr_epi32(0, 2, 4, 6, 0, 0, 0, 0)));
}

// flip_negative lane by lane (float_order and float_at_order).
__m128i flip_negative_four(__m128i x) {
  const __m128i negative = _mm_srai_epi32(x, 31);
  const __m128i flipped = _mm_sub_epi32(_mm_set1_epi32(static_cast<int>(0x80000000u)), x);
  return _mm_or_si128(_mm_andnot_si128(negative, x), _mm_and_si128(flipped, negative));
}

// make_origin_brackets for one coordinate of four finite origins, lane by lane.
void four_origin_brackets(__m256d o, __m128& below, __m128& above) {
  const __m128 nearest = _mm256_cvtpd_ps(o);
  const __m128i order = flip_negative_four(_mm_castps_si128(nearest));
  const __m256d rounded = _mm256_cvtps_pd(nearest);
  // order - 1 - (rounded >= o) and order + 1 + (rounded <= o): a true mask is -1.
  const __m128i at_or_above = narrow_mask(_mm256_cmp_pd(rounded, o, _CMP_GE_OQ));
  const __m128i at_or_below = narrow_mask(_mm256_cmp_pd(rounded, o, _CMP_LE_OQ));
  const __m128i one = _mm_set1_epi32(1);
  below = _mm_castsi128_ps(flip_negative_four(_mm_sub_epi32(_mm_add_epi32(order, at_or_above), one)));
  above = _mm_castsi128_ps(flip_negative_four(_mm_add_epi32(_mm_sub_epi32(order, at_or_below), one)));
}

// origin_is_sound and the min_t range for four rays with their own origins, side by side.
bool four_origins_are_sound(const SceneBvh& bvh, __m256d ox, __m256d oy, __m256d oz, __m256d min_t) {
  const double extent = bvh.extent;
  if (!(extent >= 0x1p-60 && extent <= 0x1p60)) return false;
  const __m256d sign = _mm256_set1_pd(-0.0), finite = _mm256_set1_pd(std::numeric_limits<double>::max());
  const __m256d abs_x = _mm256_andnot_pd(sign, ox), abs_y = _mm256_andnot_pd(sign, oy), abs_z = _mm256_andnot_pd(sign, oz);
  // |o| <= the largest double fails for NaN and the infinities: allFinite.
  __m256d sound = _mm256_and_pd(_mm256_and_pd(_mm256_cmp_pd(abs_x, finite, _CMP_LE_OQ), _mm256_cmp_pd(abs_y, finite, _CMP_LE_OQ)),
                                _mm256_cmp_pd(abs_z, finite, _CMP_LE_OQ));
  const __m256d origin_size = _mm256_max_pd(abs_x, _mm256_max_pd(abs_y, abs_z));
  sound = _mm256_and_pd(sound, _mm256_cmp_pd(origin_size, _mm256_set1_pd(0x1p20 * extent), _CMP_LE_OQ));
  if (bvh.min_sphere_radius > 0) {
    const __m256d reach = _mm256_add_pd(origin_size, _mm256_set1_pd(extent));
    const __m256d spread = _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(3.0), reach), reach);
    sound = _mm256_and_pd(sound, _mm256_cmp_pd(spread, _mm256_set1_pd(0x1p32 * extent * bvh.min_sphere_radius), _CMP_LE_OQ));
  }
  sound = _mm256_and_pd(sound, _mm256_and_pd(_mm256_cmp_pd(min_t, _mm256_setzero_pd(), _CMP_GE_OQ),
                                             _mm256_cmp_pd(min_t, _mm256_set1_pd(0x1p1000), _CMP_LE_OQ)));
  return _mm256_movemask_pd(sound) == 0xf;
}

// make_four_box_rays for four rays with their own origins and min_t, lane by lane
// side by side: each lane gets make_box_ray_from's values (the same conversions and
// choices) and the brackets make_origin_brackets gives its origin.
void make_four_own_origin_box_rays(const FourBoxRays& box, const __m256d* origin, __m256d min_t, BoxRay* box_rays) {
  const __m256d sign = _mm256_set1_pd(-0.0), zero = _mm256_setzero_pd(), tiny = _mm256_set1_pd(box_zero);
  alignas(16) float near_of[3][lanes], far_of[3][lanes], inverse_of[3][lanes];
  int positive_bits[3];
  for (int axis = 0; axis < 3; ++axis) {
    __m128 below, above;
    four_origin_brackets(origin[axis], below, above);
    const __m256d d = box.scaled[axis];
    const __m256d is_zero = _mm256_cmp_pd(_mm256_andnot_pd(sign, d), tiny, _CMP_LT_OQ);
    const __m256d positive = _mm256_or_pd(is_zero, _mm256_cmp_pd(d, zero, _CMP_GT_OQ));
    const __m128 positive_lanes = _mm_castsi128_ps(narrow_mask(positive));
    positive_bits[axis] = _mm256_movemask_pd(positive);
    // (As make_box_ray_from: the near bracket is the one that makes the entry no later.)
    _mm_store_ps(near_of[axis], _mm_blendv_ps(below, above, positive_lanes));
    _mm_store_ps(far_of[axis], _mm_blendv_ps(above, below, positive_lanes));
    _mm_store_ps(inverse_of[axis], _mm_blendv_ps(_mm256_cvtpd_ps(box.reciprocal[axis]), _mm_set1_ps(0x1p100f),
                                                 _mm_castsi128_ps(narrow_mask(is_zero))));
  }
  // box_min_threshold: min_t 2^e (1 - 2 slack) to float, one float down where it rounded up.
  const __m256d min_box_t = _mm256_mul_pd(_mm256_mul_pd(min_t, box.scale), _mm256_set1_pd(1 - 2 * traversal_slack));
  const __m128 rounded = _mm256_cvtpd_ps(min_box_t);
  const __m128i rounded_up = narrow_mask(_mm256_cmp_pd(_mm256_cvtps_pd(rounded), min_box_t, _CMP_GT_OQ));
  alignas(16) float min_threshold[lanes];
  _mm_store_ps(min_threshold, _mm_castsi128_ps(_mm_add_epi32(_mm_castps_si128(rounded), rounded_up)));
  for (int r = 0; r < lanes; ++r) {
    BoxRay& ray = box_rays[r];
    for (int axis = 0; axis < 3; ++axis) {
      const int positive = positive_bits[axis] >> r & 1, lower = 2 * axis * bvh_width;
      ray.origin_near[axis] = near_of[axis][r];
      ray.origin_far[axis] = far_of[axis][r];
      ray.inverse[axis] = inverse_of[axis][r];
      ray.near_offset[axis] = lower + (1 - positive) * bvh_width;
      ray.far_offset[axis] = lower + positive * bvh_width;
    }
    ray.min_threshold = min_threshold[r];
  }
}

}  // namespace

bool prepare_four_rays_avx2(const SceneBvh& bvh, const Ray* rays, const double* min_t, TriangleRay* triangle_rays,
                            Search* searches, BoxRay* box_rays) {
  if (bvh.nodes.empty() || !bvh.loose.empty()) return false;
  const __m256d origin[3] = {origins_along(rays, 0), origins_along(rays, 1), origins_along(rays, 2)};
  const __m256d min_t_vector = _mm256_loadu_pd(min_t);
  if (!four_origins_are_sound(bvh, origin[0], origin[1], origin[2], min_t_vector)) return false;
  FourBoxRays box;
  if (!prepare_four_rays_with(bvh, rays, min_t_vector, OwnPlaneNumerators(bvh, rays), triangle_rays, searches, box))
    return false;
  make_four_own_origin_box_rays(box, origin, min_t_vector, box_rays);
  return true;
}

void nearest_planes_avx2(const SceneBvh& bvh, const Ray* rays, const double* min_t, std::optional<PreliminaryHit>* hits) {
  const __m256d dx = directions_along(rays, 0);
  const __m256d dy = directions_along(rays, 1);
  const __m256d dz = directions_along(rays, 2);
  __m256d best_t, best_object;
  nearest_plane_hits(bvh, dx, dy, dz, _mm256_loadu_pd(min_t), OwnPlaneNumerators(bvh, rays), best_t, best_object);
  alignas(32) double t[lanes], object[lanes];
  _mm256_store_pd(t, best_t);
  _mm256_store_pd(object, best_object);
  for (int r = 0; r < lanes; ++r)
    hits[r] = object[r] >= 0 ? std::optional<PreliminaryHit>(PreliminaryHit{t[r], static_cast<int>(object[r]), -1})
                             : std::nullopt;
}

namespace {

// prepare_shared_origin_bundle_avx2 for four of its rays.
bool prepare_four(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, double min_t,
                  TriangleRay* triangle_rays, Search* searches, BoxRay* box_rays) {
  FourBoxRays box;
  if (!prepare_four_rays(bvh, origin, rays, min_t, triangle_rays, searches, box)) return false;
  const double min_ts[lanes] = {min_t, min_t, min_t, min_t};
  make_four_box_rays(box, min_ts, [&](int, float* below, float* above) {
    std::copy_n(origin.below, 3, below);
    std::copy_n(origin.above, 3, above);
  }, box_rays);
  return true;
}

}  // namespace

bool prepare_shared_origin_bundle_avx2(const SceneBvh& bvh, const BvhOrigin& origin, int count, const Ray* rays,
                                       double min_t, TriangleRay* triangle_rays, Search* searches, BoxRay* box_rays) {
  if (!origin.sound || bvh.nodes.empty() || !bvh.loose.empty() || !(min_t >= 0) || !(min_t <= 0x1p1000))
    return false;
  for (int first = 0; first < count; first += lanes)
    if (!prepare_four(bvh, origin, rays + first, min_t, triangle_rays + first, searches + first, box_rays + first))
      return false;
  return true;
}

bool trace_large_shared_origin_bundle_avx2(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, double min_t,
                                           Search* searches, bool wide_leaves) {
  return trace_large_shared_origin_bundle(bvh, origin, rays, min_t, searches, wide_leaves);
}

void traverse_bundle_avx2(const SceneBvh& bvh, int count, const Ray* rays, const TriangleRay* triangle_rays,
                          double min_t, Search* searches, const BoxRay* box_rays) {
  if (count == large_bundle)
    traverse_bundle<large_bundle>(bvh, rays, triangle_rays, min_t, searches, box_rays,
                                  std::make_index_sequence<large_bundle>());
  else
    traverse_bundle<small_bundle>(bvh, rays, triangle_rays, min_t, searches, box_rays,
                                  std::make_index_sequence<small_bundle>());
}

}  // namespace raycast::detail
