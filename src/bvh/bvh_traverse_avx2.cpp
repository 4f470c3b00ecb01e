// The BVH walk with AVX2 box tests: one 8-wide slab test per node. This file alone
// is compiled with -mavx2 -mfma (-ffp-contract=off still keeps every multiply and add
// separate; only the fused box test asks for a fused operation); bvh_traverse.cpp calls
// it only on CPUs that have AVX2 and FMA.

#include <immintrin.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "bvh_traverse_kernel.h"
#include "packet_lanes_avx2.h"

namespace raycast::detail {

namespace {

// The slab test of all 8 children of a node against one ray. Fused: each slab's t as
// fma(bound, inverse, fl(origin * inverse)), one operation fewer, for rays for which
// fused_box_test_is_sound holds (its argument is there); else (bound - origin) * inverse.
template <bool fused>
struct SlabBoxTest {
  __m256 origin_near[3], origin_far[3], inverse[3];  // fused: each bracket times the inverse
  int near_offset[3], far_offset[3];
  __m256 min_threshold;

  explicit SlabBoxTest(const BoxRay& r) {
    for (int axis = 0; axis < 3; ++axis) {
      const float scale = fused ? r.inverse[axis] : 1.0f;
      origin_near[axis] = _mm256_set1_ps(r.origin_near[axis] * scale);
      origin_far[axis] = _mm256_set1_ps(r.origin_far[axis] * scale);
      inverse[axis] = _mm256_set1_ps(r.inverse[axis]);
      near_offset[axis] = r.near_offset[axis];
      far_offset[axis] = r.far_offset[axis];
    }
    min_threshold = _mm256_set1_ps(r.min_threshold);
  }

  // The live children's mask; entries gets their entry t, +inf for the others.
  unsigned operator()(const BvhNode& node, float best_threshold, float* entries) const {
    const float* base = node.lower_x;
    __m256 entry = min_threshold, exit = _mm256_set1_ps(best_threshold);
    for (int axis = 0; axis < 3; ++axis) {
      const __m256 near = _mm256_load_ps(base + near_offset[axis]);
      const __m256 far = _mm256_load_ps(base + far_offset[axis]);
      if constexpr (fused) {
        entry = _mm256_max_ps(entry, _mm256_fmsub_ps(near, inverse[axis], origin_near[axis]));
        exit = _mm256_min_ps(exit, _mm256_fmsub_ps(far, inverse[axis], origin_far[axis]));
      } else {
        entry = _mm256_max_ps(entry, _mm256_mul_ps(_mm256_sub_ps(near, origin_near[axis]), inverse[axis]));
        exit = _mm256_min_ps(exit, _mm256_mul_ps(_mm256_sub_ps(far, origin_far[axis]), inverse[axis]));
      }
    }
    const __m256 alive = _mm256_cmp_ps(entry, _mm256_mul_ps(exit, _mm256_set1_ps(alive_factor)), _CMP_LE_OQ);
    _mm256_store_ps(entries, _mm256_blendv_ps(_mm256_set1_ps(std::numeric_limits<float>::infinity()), entry, alive));
    return static_cast<unsigned>(_mm256_movemask_ps(alive));
  }
};
using Avx2BoxTest = SlabBoxTest<false>;
using FusedBoxTest = SlabBoxTest<true>;

// The exact watertight test (leaf_triangle_t) on the four lanes of a packet at once:
// per lane the same IEEE double operations in the same order (no FMA: the
// intrinsics below are separate multiplies and subtractions), so each lane's t
// is bit-identical to intersect_triangle's.
struct Avx2LeafTest {
  const Ray& ray;
  const TriangleRay& r;
  double min_t;
  Search& search;
  // (The ray's constants are broadcast where they are used, from memory: a bundle
  // sets up sixteen of these, most of which test a packet or two.)
  Avx2LeafTest(const Ray& ray_in, const TriangleRay& r_in, double min_t_in, Search& search_in)
      : ray(ray_in), r(r_in), min_t(min_t_in), search(search_in) {}

  template <typename Packet>
  void operator()(const Packet* first, std::uint32_t count) const {
    const bool spheres = (count & leaf_has_spheres) != 0;
    count &= ~leaf_has_spheres;
    if (r.parallel) {
      if (spheres) test_packets(first, count, ray, r, min_t, search);
      return;
    }
    for (std::uint32_t k = 0; k < count; ++k) {
      const RelativePacket q = relative_packet(first[k]);
      test_relative(first[k], q, spheres);
    }
  }

  // A packet's corners relative to the origin, in this ray's axis order: the same
  // for every ray with this origin and axis order, so a bundle computes it once.
  struct RelativePacket {
    __m256d a_kx, a_ky, a_kz, b_kx, b_ky, b_kz, c_kx, c_ky, c_kz;
  };

  template <typename Packet>
  RelativePacket relative_packet(const Packet& p) const {
    const __m256d origin_x = _mm256_broadcast_sd(&r.origin[r.kx]), origin_y = _mm256_broadcast_sd(&r.origin[r.ky]),
                  origin_z = _mm256_broadcast_sd(&r.origin[r.kz]);
    return {_mm256_sub_pd(load_lanes(p.a[r.kx]), origin_x), _mm256_sub_pd(load_lanes(p.a[r.ky]), origin_y),
            _mm256_sub_pd(load_lanes(p.a[r.kz]), origin_z), _mm256_sub_pd(load_lanes(p.b[r.kx]), origin_x),
            _mm256_sub_pd(load_lanes(p.b[r.ky]), origin_y), _mm256_sub_pd(load_lanes(p.b[r.kz]), origin_z),
            _mm256_sub_pd(load_lanes(p.c[r.kx]), origin_x), _mm256_sub_pd(load_lanes(p.c[r.ky]), origin_y),
            _mm256_sub_pd(load_lanes(p.c[r.kz]), origin_z)};
  }

  // The rest of the watertight test on one packet, from its relative corners: each
  // lane's t, and the lanes whose triangle the ray hits at t >= min_t (a sphere lane's
  // bit means nothing; unused lanes, three equal corners, are never hit).
  unsigned hit_lanes(const RelativePacket& q, __m256d& t) const {
    const __m256d zero = _mm256_setzero_pd();
    const __m256d shear_x = _mm256_broadcast_sd(&r.shear_x), shear_y = _mm256_broadcast_sd(&r.shear_y),
                  shear_z = _mm256_broadcast_sd(&r.shear_z), min_t_vector = _mm256_set1_pd(min_t);
    const __m256d a_kx = q.a_kx, a_ky = q.a_ky, a_kz = q.a_kz;
    const __m256d b_kx = q.b_kx, b_ky = q.b_ky, b_kz = q.b_kz;
    const __m256d c_kx = q.c_kx, c_ky = q.c_ky, c_kz = q.c_kz;
    const __m256d ax = _mm256_sub_pd(a_kx, _mm256_mul_pd(shear_x, a_kz));
    const __m256d ay = _mm256_sub_pd(a_ky, _mm256_mul_pd(shear_y, a_kz));
    const __m256d bx = _mm256_sub_pd(b_kx, _mm256_mul_pd(shear_x, b_kz));
    const __m256d by = _mm256_sub_pd(b_ky, _mm256_mul_pd(shear_y, b_kz));
    const __m256d cx = _mm256_sub_pd(c_kx, _mm256_mul_pd(shear_x, c_kz));
    const __m256d cy = _mm256_sub_pd(c_ky, _mm256_mul_pd(shear_y, c_kz));
    const __m256d u = _mm256_sub_pd(_mm256_mul_pd(cx, by), _mm256_mul_pd(cy, bx));
    const __m256d v = _mm256_sub_pd(_mm256_mul_pd(ax, cy), _mm256_mul_pd(ay, cx));
    const __m256d w = _mm256_sub_pd(_mm256_mul_pd(bx, ay), _mm256_mul_pd(by, ax));
    const __m256d negative = _mm256_or_pd(_mm256_or_pd(_mm256_cmp_pd(u, zero, _CMP_LT_OQ), _mm256_cmp_pd(v, zero, _CMP_LT_OQ)),
                                          _mm256_cmp_pd(w, zero, _CMP_LT_OQ));
    const __m256d positive = _mm256_or_pd(_mm256_or_pd(_mm256_cmp_pd(u, zero, _CMP_GT_OQ), _mm256_cmp_pd(v, zero, _CMP_GT_OQ)),
                                          _mm256_cmp_pd(w, zero, _CMP_GT_OQ));
    const __m256d outside = _mm256_and_pd(negative, positive);
    const __m256d determinant = _mm256_add_pd(_mm256_add_pd(u, v), w);
    const __m256d rejected = _mm256_or_pd(outside, _mm256_cmp_pd(determinant, zero, _CMP_EQ_OQ));
    // Most packets miss in every lane: decide that before the slow division,
    // which only matters for lanes still in the running.
    t = zero;
    if (_mm256_movemask_pd(rejected) == 0xf) return 0;
    const __m256d t_scaled = _mm256_add_pd(
        _mm256_add_pd(_mm256_mul_pd(u, _mm256_mul_pd(shear_z, a_kz)), _mm256_mul_pd(v, _mm256_mul_pd(shear_z, b_kz))),
        _mm256_mul_pd(w, _mm256_mul_pd(shear_z, c_kz)));
    t = _mm256_div_pd(t_scaled, determinant);
    const __m256d accepted = _mm256_andnot_pd(rejected, _mm256_cmp_pd(t, min_t_vector, _CMP_GE_OQ));
    return static_cast<unsigned>(_mm256_movemask_pd(accepted));
  }

  // hit_lanes on one packet, then the offers (only for a ray that is not parallel).
  template <typename Packet>
  void test_relative(const Packet& p, const RelativePacket& q, bool spheres) const {
    __m256d t;
    unsigned mask = hit_lanes(q, t);
    if (spheres) {
      // Sphere lanes: their triangle result means nothing; ask intersect_sphere.
      for (int lane = 0; lane < bvh_packet_width; ++lane) {
        if (p.triangle[lane] != sphere_marker) continue;
        mask &= ~(1u << lane);
        const BvhPrimitive sphere = packet_lane(p, lane);
        const double sphere_t = leaf_primitive_t(sphere, ray, r, min_t);
        if (sphere_t >= min_t) offer(search, sphere_t, sphere.object, sphere.triangle);
      }
    }
    if (mask == 0) return;
    alignas(32) double ts[bvh_packet_width];
    _mm256_store_pd(ts, t);
    while (mask != 0) {
      const int lane = __builtin_ctz(mask);
      mask &= mask - 1;
      offer(search, ts[lane], p.object[lane], p.triangle[lane], &p, lane);
    }
  }
};

}  // namespace

namespace {

template <typename Packet>
unsigned packet_hits_within(const Packet& packet, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                            double max_t) {
  if (triangle_ray.parallel) return 0;
  Search unused;
  const Avx2LeafTest test(ray, triangle_ray, min_t, unused);
  __m256d t;
  const unsigned mask = test.hit_lanes(test.relative_packet(packet), t);
  if (mask == 0) return 0;
  const __m256d within = _mm256_cmp_pd(t, _mm256_set1_pd(max_t), _CMP_LE_OQ);
  return mask & static_cast<unsigned>(_mm256_movemask_pd(within));
}

}  // namespace

unsigned packet_hits_within_avx2(const BvhPacket& packet, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                                 double max_t) {
  return packet_hits_within(packet, ray, triangle_ray, min_t, max_t);
}
unsigned packet_hits_within_avx2(const BvhFloatPacket& packet, const Ray& ray, const TriangleRay& triangle_ray,
                                 double min_t, double max_t) {
  return packet_hits_within(packet, ray, triangle_ray, min_t, max_t);
}

namespace {

// traverse_avx2 with the plain box test (a function of its own, so that the fused walk
// of the common case is laid out as it was before there were two).
[[gnu::noinline]] void traverse_unfused_avx2(const SceneBvh& bvh, const Ray& ray, const TriangleRay& triangle_ray,
                                             double min_t, Search& search, const BoxRay& box_ray) {
  with_packets(bvh, [&](const auto* packets) {
    traverse_with(bvh, packets, search, Avx2BoxTest(box_ray), Avx2LeafTest(ray, triangle_ray, min_t, search));
  });
}

}  // namespace

void traverse_avx2(const SceneBvh& bvh, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                   Search& search, const BoxRay& box_ray) {
  if (!fused_box_test_is_sound(bvh.extent, box_ray)) {
    traverse_unfused_avx2(bvh, ray, triangle_ray, min_t, search, box_ray);
    return;
  }
  with_packets(bvh, [&](const auto* packets) {
    traverse_with(bvh, packets, search, FusedBoxTest(box_ray), Avx2LeafTest(ray, triangle_ray, min_t, search));
  });
}

void traverse_interleaved_avx2(const SceneBvh& bvh, int count, const int* slots, const Ray* rays,
                               const TriangleRay* triangle_rays, const double* min_t, Search* searches,
                               const BoxRay* box_rays) {
  // Each ray's walk is traverse_with's, cut where it moves to a node or a leaf: that was
  // asked for (prefetched) when it was pushed, and the next walk takes its turn, so that
  // the waits of several rays for memory overlap. A leaf too: most leaf tests waited on
  // their packets' first load. Each ray opens the same nodes and leaves in the same
  // order as alone.
  // Up to interleaved_rays walks are in flight; a finished walk's slot takes the next
  // ray at once, so that the overlap does not thin out as the walks of a group end.
  const std::size_t capacity = static_cast<std::size_t>(bvh.max_depth) * (bvh_width - 1) + 1;
  thread_local std::vector<StackEntry> stack_storage;
  if (stack_storage.size() < capacity * interleaved_rays) stack_storage.resize(capacity * interleaved_rays);
  struct Walk {
    StackEntry* stack;
    int size;
    std::int32_t node;    // the node or leaf to open next
    std::uint32_t leaf;  // > 0: node is a leaf of this many packets
    int ray;  // its slot in the arrays
  };
  Walk walks[interleaved_rays];
  int live_count = 0;
  int next_ray = 0;
  const BvhNode* nodes = bvh.nodes.data();
  with_packets(bvh, [&](const auto* packets) {
    for (; live_count < std::min(count, interleaved_rays); ++live_count, ++next_ray)
      walks[live_count] = {stack_storage.data() + capacity * static_cast<std::size_t>(live_count), 0, 0, 0, slots[next_ray]};
    prefetch_child(nodes, packets, 0, 0);
    while (live_count > 0) {
      for (int k = 0; k < live_count;) {
        Walk& w = walks[k];
        const int r = w.ray;
        Search& search = searches[r];
        const Avx2LeafTest leaf_test(rays[r], triangle_rays[r], min_t[r], search);
        if (w.leaf != 0) {
          leaf_test(packets + w.node, w.leaf);
        } else {
          // Open the node: push the live children sorted by entry, nearest on top.
          alignas(32) float entries[bvh_width];
          const BvhNode& current = nodes[w.node];
          const unsigned mask = Avx2BoxTest(box_rays[r])(current, search.best_threshold, entries);
          push_live_children(current, mask, entries, w.stack, w.size, nodes, packets);
        }
        // Take the nearest waiting child still alive.
        bool moved = false;
        while (w.size > 0) {
          const StackEntry next = w.stack[--w.size];
          if (next.entry > search.best_threshold * alive_factor) continue;
          w.node = next.child;
          w.leaf = next.count;
          moved = true;
          break;
        }
        if (moved) {
          ++k;
        } else if (next_ray < count) {
          w = {w.stack, 0, 0, 0, slots[next_ray++]};  // finished: its place takes the next ray (the root is cached)
          ++k;
        } else {
          std::swap(w, walks[--live_count]);  // finished, none left: its place goes to the last walk
        }
      }
    }
  });
}

namespace {

// The number of rays set up side by side (the double lanes of an AVX2 register).
constexpr int lanes = 4;

// Component axis of four rays' origins or directions, side by side (lane r for ray r).
__m256d origins_along(const Ray* rays, int axis) {
  return _mm256_setr_pd(rays[0].origin[axis], rays[1].origin[axis], rays[2].origin[axis], rays[3].origin[axis]);
}
__m256d directions_along(const Ray* rays, int axis) {
  return _mm256_setr_pd(rays[0].direction[axis], rays[1].direction[axis], rays[2].direction[axis], rays[3].direction[axis]);
}

// Eigen's dot product v . n of four vectors (side by side) with n: (x nx + y ny) + z nz.
__m256d dot_with(const Eigen::Vector3d& n, __m256d x, __m256d y, __m256d z) {
  return _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(x, _mm256_set1_pd(n[0])), _mm256_mul_pd(y, _mm256_set1_pd(n[1]))),
                       _mm256_mul_pd(z, _mm256_set1_pd(n[2])));
}

// intersect_plane for four rays on every plane (lane r for ray r): its denominator
// (Eigen's dot: (x nx + y ny) + z nz), the numerator plane_numerator(k) gives (point -
// origin) . normal of plane k for the four rays, the division and the conditions; each ray's nearest plane
// hit is kept, the lower object on equal t. Object -1 in a lane without a plane hit.
template <typename PlaneNumerator>
void nearest_plane_hits(const SceneBvh& bvh, __m256d dx, __m256d dy, __m256d dz, __m256d min_t_vector,
                        const PlaneNumerator& plane_numerator, __m256d& best_t, __m256d& best_object) {
  const __m256d zero = _mm256_setzero_pd();
  best_t = _mm256_set1_pd(std::numeric_limits<double>::infinity()), best_object = _mm256_set1_pd(-1);
  for (std::size_t k = 0; k < bvh.planes.size(); ++k) {
    const Eigen::Vector3d& n = bvh.planes[k].plane.normal;
    const __m256d object = _mm256_set1_pd(bvh.planes[k].object);
    const __m256d denominator = dot_with(n, dx, dy, dz);
    const __m256d t = _mm256_div_pd(plane_numerator(k), denominator);
    const __m256d hit = _mm256_and_pd(_mm256_cmp_pd(denominator, zero, _CMP_NEQ_OQ), _mm256_cmp_pd(t, min_t_vector, _CMP_GE_OQ));
    const __m256d tie_won = _mm256_and_pd(_mm256_cmp_pd(t, best_t, _CMP_EQ_OQ), _mm256_cmp_pd(object, best_object, _CMP_LT_OQ));
    const __m256d better = _mm256_and_pd(
        hit, _mm256_or_pd(_mm256_or_pd(_mm256_cmp_pd(best_object, zero, _CMP_LT_OQ), _mm256_cmp_pd(t, best_t, _CMP_LT_OQ)),
                          tie_won));
    best_t = _mm256_blendv_pd(best_t, t, better);
    best_object = _mm256_blendv_pd(best_object, object, better);
  }
}

// intersect_plane's numerator (point - origin) . normal of plane k for four rays with
// their own origins, component by component (nearest_plane_hits' plane_numerator).
struct OwnPlaneNumerators {
  OwnPlaneNumerators(const SceneBvh& bvh_in, const Ray* rays)
      : bvh(bvh_in), ox(origins_along(rays, 0)), oy(origins_along(rays, 1)), oz(origins_along(rays, 2)) {}
  const SceneBvh& bvh;
  __m256d ox, oy, oz;
  __m256d operator()(std::size_t k) const {
    const Plane& plane = bvh.planes[k].plane;
    return dot_with(plane.normal, _mm256_sub_pd(_mm256_set1_pd(plane.point[0]), ox),
                    _mm256_sub_pd(_mm256_set1_pd(plane.point[1]), oy), _mm256_sub_pd(_mm256_set1_pd(plane.point[2]), oz));
  }
};

// What prepare_four_rays leaves for the box tests of four rays: the box-space
// directions and their reciprocals (lane r for ray r), the box exponents, and the
// triangle tests' axis choice as bit masks (bit r for ray r); also the triangle tests'
// shears side by side (x, y, z: what the triangle rays hold), for leaf tests that lay
// rays out lane by lane.
struct FourBoxRays {
  __m256d scaled[3], reciprocal[3];
  __m256d scale;  // 2^exponent (box t over exact t), exactly
  int exponents[lanes];
  int y_bits, z_bits, swap_bits;
  __m256d shear[3];
};

// prepare_shared_origin_bundle_avx2 for four of its rays, but for their box rays:
// the triangle rays and searches (planes offered) are finished, the box tests'
// values left in `box` for the caller to lay out.
//
// plane_numerator(k) gives intersect_plane's numerator (point - origin) . normal of plane k
// for the four rays; min_t is each ray's.
template <typename PlaneNumerator>
bool prepare_four_rays_with(const SceneBvh& bvh, const Ray* rays, __m256d min_t_vector, const PlaneNumerator& plane_numerator,
                            TriangleRay* triangle_rays, Search* searches, FourBoxRays& box) {
  // The four rays' direction components side by side, lane r for ray r.
  const __m256d dx = directions_along(rays, 0);
  const __m256d dy = directions_along(rays, 1);
  const __m256d dz = directions_along(rays, 2);
  // What prepare_ray checks per ray: a finite direction whose largest component is in
  // [2^-1000, 2^1000] (then it is not zero and the float walk is sound). NaN fails every comparison.
  const __m256d sign = _mm256_set1_pd(-0.0), huge = _mm256_set1_pd(0x1p1000);
  const __m256d abs_x = _mm256_andnot_pd(sign, dx), abs_y = _mm256_andnot_pd(sign, dy), abs_z = _mm256_andnot_pd(sign, dz);
  const __m256d largest = _mm256_max_pd(abs_x, _mm256_max_pd(abs_y, abs_z));
  const __m256d sound = _mm256_and_pd(
      _mm256_and_pd(_mm256_cmp_pd(abs_x, huge, _CMP_LE_OQ), _mm256_cmp_pd(abs_y, huge, _CMP_LE_OQ)),
      _mm256_and_pd(_mm256_cmp_pd(abs_z, huge, _CMP_LE_OQ), _mm256_cmp_pd(largest, _mm256_set1_pd(0x1p-1000), _CMP_GE_OQ)));
  if (_mm256_movemask_pd(sound) != 0xf) return false;

  // The triangle test's axes (choose_triangle_axes's choice, lane by lane with
  // blends): kz the largest component (the first on ties), then (kx, ky) = (1, 2),
  // (2, 0) or (0, 1) for kz = 0, 1, 2, swapped when d[kz] < 0.
  const __m256d y_over_x = _mm256_cmp_pd(abs_y, abs_x, _CMP_GT_OQ);
  const __m256d z_largest = _mm256_cmp_pd(abs_z, _mm256_blendv_pd(abs_x, abs_y, y_over_x), _CMP_GT_OQ);
  const __m256d d_kz = _mm256_blendv_pd(_mm256_blendv_pd(dx, dy, y_over_x), dz, z_largest);
  const __m256d first = _mm256_blendv_pd(_mm256_blendv_pd(dy, dz, y_over_x), dx, z_largest);
  const __m256d second = _mm256_blendv_pd(_mm256_blendv_pd(dz, dx, y_over_x), dy, z_largest);
  const __m256d swap = _mm256_cmp_pd(d_kz, _mm256_setzero_pd(), _CMP_LT_OQ);
  const __m256d d_kx = _mm256_blendv_pd(first, second, swap), d_ky = _mm256_blendv_pd(second, first, swap);
  const int y_bits = _mm256_movemask_pd(y_over_x), z_bits = _mm256_movemask_pd(z_largest);
  const int swap_bits = _mm256_movemask_pd(swap);
  box.y_bits = y_bits, box.z_bits = z_bits, box.swap_bits = swap_bits;
  for (int r = 0; r < lanes; ++r) {
    TriangleRay& triangle_ray = triangle_rays[r];
    for (int k = 0; k < 3; ++k) triangle_ray.origin[k] = rays[r].origin[k];
    set_triangle_axes(triangle_ray, (z_bits >> r & 1) ? 2 : (y_bits >> r & 1), (swap_bits >> r & 1) != 0);
    triangle_ray.parallel = false;  // the largest component is at least 2^-1000
  }
  box.shear[0] = _mm256_div_pd(d_kx, d_kz);
  box.shear[1] = _mm256_div_pd(d_ky, d_kz);
  box.shear[2] = _mm256_div_pd(_mm256_set1_pd(1.0), d_kz);
  alignas(32) double shear_x[lanes], shear_y[lanes], shear_z[lanes], largest_of[lanes];
  _mm256_store_pd(shear_x, box.shear[0]);
  _mm256_store_pd(shear_y, box.shear[1]);
  _mm256_store_pd(shear_z, box.shear[2]);
  _mm256_store_pd(largest_of, largest);

  // Box space: the direction scaled by 2^-exponent (exact; the power of two built
  // from the exponent bits of the largest component), and the reciprocals side by side.
  const __m256i exponent_bits = _mm256_and_si256(_mm256_castpd_si256(largest), _mm256_set1_epi64x(0x7ffLL << 52));
  const __m256d unit = _mm256_castsi256_pd(_mm256_sub_epi64(_mm256_set1_epi64x(2046LL << 52), exponent_bits));
  const __m256d one = _mm256_set1_pd(1.0);
  box.scale = _mm256_castsi256_pd(exponent_bits);
  box.scaled[0] = _mm256_mul_pd(dx, unit), box.scaled[1] = _mm256_mul_pd(dy, unit), box.scaled[2] = _mm256_mul_pd(dz, unit);
  for (int axis = 0; axis < 3; ++axis) box.reciprocal[axis] = _mm256_div_pd(one, box.scaled[axis]);
  int* exponents = box.exponents;
  for (int r = 0; r < lanes; ++r) exponents[r] = box_exponent(largest_of[r]);

  __m256d best_t, best_object;
  nearest_plane_hits(bvh, dx, dy, dz, min_t_vector, plane_numerator, best_t, best_object);
  alignas(32) double plane_t[lanes], plane_object[lanes];
  _mm256_store_pd(plane_t, best_t);
  _mm256_store_pd(plane_object, best_object);

  for (int r = 0; r < lanes; ++r) {
    TriangleRay& triangle_ray = triangle_rays[r];
    triangle_ray.shear_x = shear_x[r], triangle_ray.shear_y = shear_y[r], triangle_ray.shear_z = shear_z[r];
    Search& search = searches[r];
    search.found = false;
    search.best_threshold = std::numeric_limits<float>::infinity();
    search.threshold_scale = power_of_two(exponents[r]) * (1 + 2 * traversal_slack);
    if (plane_object[r] >= 0) offer(search, plane_t[r], static_cast<int>(plane_object[r]), -1);
  }
  return true;
}

// prepare_four_rays_with for four rays from origin.origin, whose plane numerators come precomputed.
bool prepare_four_rays(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, double min_t,
                       TriangleRay* triangle_rays, Search* searches, FourBoxRays& box) {
  return prepare_four_rays_with(
      bvh, rays, _mm256_set1_pd(min_t),
      [&](std::size_t k) { return _mm256_set1_pd(origin.plane_numerators[k]); },
      triangle_rays, searches, box);
}

// Each of four rays' box ray (make_box_ray_from) from the side-by-side set-up, with
// its min_t and the origin brackets brackets(r, below, above) gives ray r.
template <typename Brackets>
void make_four_box_rays(const FourBoxRays& box, const double* min_t, const Brackets& brackets, BoxRay* box_rays) {
  alignas(32) double scaled_of[3][lanes], reciprocal_of[3][lanes];
  for (int axis = 0; axis < 3; ++axis) {
    _mm256_store_pd(scaled_of[axis], box.scaled[axis]);
    _mm256_store_pd(reciprocal_of[axis], box.reciprocal[axis]);
  }
  for (int r = 0; r < lanes; ++r) {
    const double scaled_r[3] = {scaled_of[0][r], scaled_of[1][r], scaled_of[2][r]};
    const double reciprocal_r[3] = {reciprocal_of[0][r], reciprocal_of[1][r], reciprocal_of[2][r]};
    float below[3], above[3];
    brackets(r, below, above);
    make_box_ray_from(scaled_r, reciprocal_r, below, above, min_t[r], box.exponents[r], box_rays[r]);
  }
}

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

// One child waiting in the bundle walk: each ray's entry t, eight rays per register.
template <int groups>
struct alignas(32) Waiting {
  __m256 entry[groups];  // lane r of group g: ray 8 g + r's entry, +inf where it does not enter the child
  std::int32_t child;
  std::uint32_t count;  // > 0: a leaf of this many packets
  float key;            // the smallest entry: the bundle's visiting order
};

// The box tests of a bundle whose rays share the origin's float brackets and go the
// same way along every axis (neighbouring viewing rays, nearly always): the bound
// minus origin differences are the same for all of them, so a node is tested child
// by child with eight rays per register, and a first interval test over the
// bundle's range of reciprocals skips the children that no ray can enter.
template <int groups>
struct SharedSlabTest {
  int near_offset[3], far_offset[3];
  float origin_near[3], origin_far[3];
  __m256 inverse[groups][3], min_threshold[groups];
  __m256 lowest_inverse[3], highest_inverse[3], lowest_min_threshold;

  // Whether the rays qualify (else the per-ray tests are used).
  static bool applies(const BoxRay* box_rays, int count) {
    for (int r = 1; r < count; ++r)
      for (int axis = 0; axis < 3; ++axis)
        if (box_rays[r].near_offset[axis] != box_rays[0].near_offset[axis] ||
            box_rays[r].origin_near[axis] != box_rays[0].origin_near[axis] ||
            box_rays[r].origin_far[axis] != box_rays[0].origin_far[axis])
          return false;
    return true;
  }

  SharedSlabTest(const BoxRay* box_rays, int count) {
    for (int axis = 0; axis < 3; ++axis) {
      near_offset[axis] = box_rays[0].near_offset[axis], far_offset[axis] = box_rays[0].far_offset[axis];
      origin_near[axis] = box_rays[0].origin_near[axis], origin_far[axis] = box_rays[0].origin_far[axis];
    }
    alignas(32) float lanes[3][8 * groups], minimum[8 * groups];
    for (int r = 0; r < 8 * groups; ++r) {
      const BoxRay& ray = box_rays[r < count ? r : 0];  // spare lanes copy ray 0 (never active)
      for (int axis = 0; axis < 3; ++axis) lanes[axis][r] = ray.inverse[axis];
      minimum[r] = ray.min_threshold;
    }
    set_lanes(lanes, minimum);
  }

  // The same from the rays' values laid out lane by lane (8 groups lanes each, every
  // lane a ray of the bundle), and the slab choice they all share.
  SharedSlabTest(const float (&lanes)[3][8 * groups], const float (&minimum)[8 * groups], const BoxRay& shared) {
    for (int axis = 0; axis < 3; ++axis) {
      near_offset[axis] = shared.near_offset[axis], far_offset[axis] = shared.far_offset[axis];
      origin_near[axis] = shared.origin_near[axis], origin_far[axis] = shared.origin_far[axis];
    }
    set_lanes(lanes, minimum);
  }

  // The node's near and far differences per axis (8 children each), and the
  // children some ray may enter: for each ray, entry >= the interval's entry and
  // exit <= the interval's exit (float products are monotonic in the reciprocal,
  // so the extremes are at the range's ends), so no child the per-ray test keeps is lost.
  unsigned candidates(const BvhNode& node, float highest_best, __m256* near, __m256* far) const {
    const float* base = node.lower_x;
    __m256 entry = lowest_min_threshold, exit = _mm256_set1_ps(highest_best);
    for (int axis = 0; axis < 3; ++axis) {
      near[axis] = _mm256_sub_ps(_mm256_load_ps(base + near_offset[axis]), _mm256_set1_ps(origin_near[axis]));
      far[axis] = _mm256_sub_ps(_mm256_load_ps(base + far_offset[axis]), _mm256_set1_ps(origin_far[axis]));
      entry = _mm256_max_ps(entry, _mm256_min_ps(_mm256_mul_ps(near[axis], lowest_inverse[axis]),
                                                 _mm256_mul_ps(near[axis], highest_inverse[axis])));
      exit = _mm256_min_ps(exit, _mm256_max_ps(_mm256_mul_ps(far[axis], lowest_inverse[axis]),
                                               _mm256_mul_ps(far[axis], highest_inverse[axis])));
    }
    return static_cast<unsigned>(
        _mm256_movemask_ps(_mm256_cmp_ps(entry, _mm256_mul_ps(exit, _mm256_set1_ps(alive_factor)), _CMP_LE_OQ)));
  }

  // One child against eight rays (group g): lane by lane Avx2BoxTest's operations on
  // the same operands, so the same entries and the same verdicts. +inf where a ray
  // does not enter the child or is not among the live lanes.
  __m256 entries(int g, const float* near, const float* far, __m256 best, __m256 live, unsigned& mask) const {
    __m256 entry = min_threshold[g], exit = best;
    for (int axis = 0; axis < 3; ++axis) {
      entry = _mm256_max_ps(entry, _mm256_mul_ps(_mm256_broadcast_ss(near + 8 * axis), inverse[g][axis]));
      exit = _mm256_min_ps(exit, _mm256_mul_ps(_mm256_broadcast_ss(far + 8 * axis), inverse[g][axis]));
    }
    const __m256 alive =
        _mm256_and_ps(_mm256_cmp_ps(entry, _mm256_mul_ps(exit, _mm256_set1_ps(alive_factor)), _CMP_LE_OQ), live);
    mask = static_cast<unsigned>(_mm256_movemask_ps(alive));
    return _mm256_blendv_ps(_mm256_set1_ps(std::numeric_limits<float>::infinity()), entry, alive);
  }

 private:
  // The per-lane reciprocals and thresholds, and their bundle-wide extremes in every lane.
  void set_lanes(const float (&lanes)[3][8 * groups], const float (&minimum)[8 * groups]) {
    __m256 lowest[3], highest[3], lowest_min = _mm256_load_ps(minimum);
    for (int axis = 0; axis < 3; ++axis) lowest[axis] = highest[axis] = _mm256_load_ps(lanes[axis]);
    for (int g = 0; g < groups; ++g) {
      for (int axis = 0; axis < 3; ++axis) {
        inverse[g][axis] = _mm256_load_ps(lanes[axis] + 8 * g);
        lowest[axis] = _mm256_min_ps(lowest[axis], inverse[g][axis]);
        highest[axis] = _mm256_max_ps(highest[axis], inverse[g][axis]);
      }
      min_threshold[g] = _mm256_load_ps(minimum + 8 * g);
      lowest_min = _mm256_min_ps(lowest_min, min_threshold[g]);
    }
    for (int axis = 0; axis < 3; ++axis) {
      lowest_inverse[axis] = broadcast_lowest(lowest[axis]);
      highest_inverse[axis] = broadcast_highest(highest[axis]);
    }
    lowest_min_threshold = broadcast_lowest(lowest_min);
  }

  // The least / greatest of eight floats in every lane.
  static __m256 broadcast_lowest(__m256 x) {
    x = _mm256_min_ps(x, _mm256_permute2f128_ps(x, x, 1));
    x = _mm256_min_ps(x, _mm256_shuffle_ps(x, x, _MM_SHUFFLE(1, 0, 3, 2)));
    return _mm256_min_ps(x, _mm256_shuffle_ps(x, x, _MM_SHUFFLE(2, 3, 0, 1)));
  }
  static __m256 broadcast_highest(__m256 x) {
    x = _mm256_max_ps(x, _mm256_permute2f128_ps(x, x, 1));
    x = _mm256_max_ps(x, _mm256_shuffle_ps(x, x, _MM_SHUFFLE(1, 0, 3, 2)));
    return _mm256_max_ps(x, _mm256_shuffle_ps(x, x, _MM_SHUFFLE(2, 3, 0, 1)));
  }
};

// The ordered walk of a bundle of up to 16 rays (one float lane each, eight to a
// register): every node is fetched once for the whole bundle; each ray keeps its
// own entries, thresholds and hits. A child waits with every ray's entry (+inf for
// rays that do not enter it, which therefore never open it) and is opened for the
// rays whose best hit does not rule it out; leaves are tested at once for those rays.
// Nodes are opened with slab_test when the rays share slabs, else with each ray's
// own box_tests (exactly one of the two is given).
template <int bundle_size, typename Packet, typename LeafTest>
void walk_bundle(const SceneBvh& bvh, const Packet* packets, const Search* searches,
                 const SharedSlabTest<(bundle_size + 7) / 8>* slab_test, const Avx2BoxTest* box_tests,
                 const LeafTest& leaf_test) {
  constexpr int groups = (bundle_size + 7) / 8, lanes = 8 * groups;
  const __m256 infinity = _mm256_set1_ps(std::numeric_limits<float>::infinity());
  const __m256 largest_limit = _mm256_set1_ps(std::numeric_limits<float>::max());
  static_assert(bundle_size <= 16, "an active mask of 16 bits, two registers of entries");
  // Per ray, the largest entry still worth opening: best t (box space, rounded up)
  // times the slack factor, kept finite so that +inf entries never pass.
  alignas(32) float thresholds[lanes] = {};
  __m256 best[groups], limit[groups];
  float highest_best = 0;  // the largest best threshold of the bundle
  const auto load_limits = [&] {
    highest_best = 0;
    for (int r = 0; r < bundle_size; ++r) {
      thresholds[r] = searches[r].best_threshold;
      highest_best = std::max(highest_best, thresholds[r]);
    }
    for (int g = 0; g < groups; ++g) {
      best[g] = _mm256_load_ps(thresholds + 8 * g);
      limit[g] = _mm256_min_ps(_mm256_mul_ps(best[g], _mm256_set1_ps(alive_factor)), largest_limit);
    }
  };
  // Lane masks of the active rays, per group.
  const auto live_lanes = [](unsigned active, int g) {
    const __m256i bits = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    const __m256i mine = _mm256_and_si256(_mm256_set1_epi32(static_cast<int>(active >> (8 * g) & 0xff)), bits);
    return _mm256_castsi256_ps(_mm256_cmpeq_epi32(mine, bits));
  };
  const __m256i rows = _mm256_setr_epi32(0, 8, 16, 24, 32, 40, 48, 56);

  TraversalStack<Waiting<groups>, 128> stack_room(bvh);
  Waiting<groups>* stack = stack_room.data();
  int size = 0;
  const BvhNode* nodes = bvh.nodes.data();
  load_limits();
  std::int32_t node = 0;
  unsigned active = (1u << bundle_size) - 1;
  // Pushes a child whose entries are filled in, keeping the children pushed since
  // `first` sorted with the nearest on top (smallest: the lane-wise least entries).
  const auto push = [&](Waiting<groups>& item, const BvhNode& current, int slot, __m256 smallest, int first) {
    __m128 low = _mm_min_ps(_mm256_castps256_ps128(smallest), _mm256_extractf128_ps(smallest, 1));
    low = _mm_min_ps(low, _mm_movehl_ps(low, low));
    low = _mm_min_ss(low, _mm_movehdup_ps(low));
    item.child = current.child[slot], item.count = current.count[slot], item.key = _mm_cvtss_f32(low);
    prefetch_child(nodes, packets, item.child, item.count);
    int k = size++;
    while (k > first && stack[k - 1].key < item.key) {
      stack[k] = stack[k - 1];
      --k;
    }
    stack[k] = item;
  };

  // Opens a node for the active rays through the shared-slab tests: pushes the live
  // children, nearest first.
  const auto open_shared = [&](const BvhNode& current) {
    __m256 near[3], far[3];
    unsigned any = slab_test->candidates(current, highest_best, near, far);
    if (any == 0) return;
    alignas(32) float near_of[3][bvh_width], far_of[3][bvh_width];
    for (int axis = 0; axis < 3; ++axis) {
      _mm256_store_ps(near_of[axis], near[axis]);
      _mm256_store_ps(far_of[axis], far[axis]);
    }
    __m256 live[groups];
    for (int g = 0; g < groups; ++g) live[g] = live_lanes(active, g);
    const int first = size;
    while (any != 0) {
      const int slot = __builtin_ctz(any);
      any &= any - 1;
      Waiting<groups> item;
      __m256 smallest = infinity;
      unsigned entering = 0;
      for (int g = 0; g < groups; ++g) {
        unsigned mask;
        item.entry[g] = slab_test->entries(g, &near_of[0][slot], &far_of[0][slot], best[g], live[g], mask);
        entering |= mask;
        smallest = _mm256_min_ps(smallest, item.entry[g]);
      }
      if (entering != 0) push(item, current, slot, smallest, first);
    }
  };

  // The same through each active ray's own box test (rays that do not share slabs).
  const auto open_per_ray = [&](const BvhNode& current) {
    // Row r: ray r's entries into the 8 children (+inf where it does not enter).
    alignas(32) float entries[lanes][bvh_width];
    unsigned any = 0;
    for (int r = 0; r < lanes; ++r) {
      if (r < bundle_size && (active >> r & 1))
        any |= box_tests[r](current, searches[r].best_threshold, entries[r]);
      else
        _mm256_store_ps(entries[r], infinity);
    }
    const int first = size;
    while (any != 0) {
      const int slot = __builtin_ctz(any);
      any &= any - 1;
      // Column slot: every ray's entry into this child.
      Waiting<groups> item;
      __m256 smallest = infinity;
      for (int g = 0; g < groups; ++g) {
        item.entry[g] = _mm256_i32gather_ps(&entries[8 * g][slot], rows, 4);
        smallest = _mm256_min_ps(smallest, item.entry[g]);
      }
      push(item, current, slot, smallest, first);
    }
  };

  while (true) {
    if (slab_test != nullptr)
      open_shared(nodes[node]);
    else
      open_per_ray(nodes[node]);
    // Take the nearest waiting child that some ray still needs; test leaves at once.
    while (true) {
      if (size == 0) return;
      const Waiting<groups>& next = stack[--size];
      active = 0;
      for (int g = 0; g < groups; ++g)
        active |= static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(next.entry[g], limit[g], _CMP_LE_OQ))) << (8 * g);
      if (active == 0) continue;
      if (next.count == 0) {
        node = next.child;
        break;
      }
      leaf_test(packets + next.child, next.count, active);
      load_limits();
    }
  }
}

// How a thread's recent bundle leaves went for the AVX-512 leaf test: each leaf it would
// pay on (wide_pays) counted among all. Used only where most of them would: executing
// AVX-512 instructions here and there slows the code around them on this CPU (a render of
// the height field, where 3% of bundle leaves would take it, was 4-5% slower with it on),
// while where most leaves take it (the soup, 80%) it is 20% faster. The answers are the
// same either way; only the speed depends on this history.
struct WideLeafHistory {
  static constexpr std::uint32_t window = 4096;  // leaves per verdict
  std::uint32_t leaves = 0, worthy = 0;
  bool use = true;
  void count(bool pays) {
    ++leaves;
    worthy += pays;
    if (leaves == window) {
      use = 10 * worthy >= 7 * leaves;
      leaves = worthy = 0;
    }
  }
};
thread_local WideLeafHistory wide_leaf_history;

// The leaf test of a bundle walk: each live ray's exact test of the leaf's packets.
// When the rays share their origin bitwise and their axis order (shared_corners:
// neighbouring viewing rays, none parallel), they subtract the same origin coordinate
// from the same corner coordinate, so the relative corners are computed once per packet.
template <int bundle_size>
struct BundleLeafTest {
  const Avx2LeafTest* leaf_tests;
  bool shared_corners;
  // The rays laid out for the AVX-512 leaf test (sixteen rays with shared corners, on a
  // CPU with AVX-512F), else null.
  const SharedCornerRays* wide = nullptr;
  Search* searches = nullptr;
  WideLeafHistory* history = nullptr;  // set with wide
  bool always_wide = false;            // WideLeafPolicy::always: whatever the history says

  // Whether the AVX-512 test is the cheaper for these active rays: it tests four
  // triangles (one register each) per group of eight with a live ray, the AVX2 test
  // one register of four triangles per live ray.
  static bool wide_pays(unsigned active) {
    const int groups_live = ((active & 0xff) != 0) + ((active >> 8) != 0);
    return __builtin_popcount(active) > 4 * groups_live;
  }

  template <typename Packet>
  void operator()(const Packet* first, std::uint32_t count, unsigned active) const {
    if (wide != nullptr && !(count & leaf_has_spheres)) {
      const bool pays = wide_pays(active);
      history->count(pays);
      if (pays && (always_wide || history->use)) {
        test_shared_corner_leaf_avx512(first, count, active, *wide, searches);
        return;
      }
    }
    if (shared_corners && !(count & leaf_has_spheres)) {
      for (std::uint32_t k = 0; k < count; ++k) {
        const Avx2LeafTest::RelativePacket q = leaf_tests[0].relative_packet(first[k]);
        for (int r = 0; r < bundle_size; ++r)
          if (active >> r & 1) leaf_tests[r].test_relative(first[k], q, false);
      }
      return;
    }
    for (int r = 0; r < bundle_size; ++r)
      if (active >> r & 1) leaf_tests[r](first, count);
  }
};

template <std::size_t... index>
std::array<Avx2LeafTest, sizeof...(index)> make_leaf_tests(const Ray* rays, const TriangleRay* triangle_rays, double min_t,
                                                            Search* searches, std::index_sequence<index...>) {
  return {Avx2LeafTest(rays[index], triangle_rays[index], min_t, searches[index])...};
}

template <int bundle_size, std::size_t... index>
void traverse_bundle(const SceneBvh& bvh, const Ray* rays, const TriangleRay* triangle_rays, double min_t,
                     Search* searches, const BoxRay* box_rays, std::index_sequence<index...> sequence) {
  const auto leaf_tests = make_leaf_tests(rays, triangle_rays, min_t, searches, sequence);
  bool shared_corners = true;
  for (int r = 0; r < bundle_size; ++r) {
    const TriangleRay& t = triangle_rays[r];
    shared_corners = shared_corners && !t.parallel && t.kx == triangle_rays[0].kx &&
                     t.ky == triangle_rays[0].ky && t.kz == triangle_rays[0].kz &&
                     std::memcmp(t.origin, triangle_rays[0].origin, sizeof t.origin) == 0;
  }
  const BundleLeafTest<bundle_size> leaf_test{leaf_tests.data(), shared_corners};
  using SlabTest = SharedSlabTest<(bundle_size + 7) / 8>;
  if (SlabTest::applies(box_rays, bundle_size)) {
    const SlabTest slab_test(box_rays, bundle_size);
    with_packets(bvh, [&](const auto* packets) {
      walk_bundle<bundle_size>(bvh, packets, searches, &slab_test, nullptr, leaf_test);
    });
  } else {
    const Avx2BoxTest box_tests[bundle_size] = {Avx2BoxTest(box_rays[index])...};
    with_packets(bvh, [&](const auto* packets) {
      walk_bundle<bundle_size>(bvh, packets, searches, nullptr, box_tests, leaf_test);
    });
  }
}

}  // namespace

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

// The slab choice of four rays along one axis from their side-by-side set-up, as
// make_box_ray_from makes it: where each ray goes up the axis (or is taken as not moving
// along it: all ones in positive) and the float reciprocals (2^100 where not moving).
struct FourSlabs {
  __m256d positive;
  __m128 inverse;
};
FourSlabs four_slabs(const FourBoxRays& box, int axis) {
  const __m256d d = box.scaled[axis];
  const __m256d is_zero = _mm256_cmp_pd(_mm256_andnot_pd(_mm256_set1_pd(-0.0), d), _mm256_set1_pd(box_zero), _CMP_LT_OQ);
  const __m256d positive = _mm256_or_pd(is_zero, _mm256_cmp_pd(d, _mm256_setzero_pd(), _CMP_GT_OQ));
  const __m128 inverse = _mm_blendv_ps(_mm256_cvtpd_ps(box.reciprocal[axis]), _mm_set1_ps(0x1p100f),
                                       _mm_castsi128_ps(narrow_mask(is_zero)));
  return {positive, inverse};
}

// box_min_threshold for four rays: min_t 2^e (1 - 2 slack) to float, one float down
// where it rounded up.
__m128 four_min_thresholds(__m256d min_t, const FourBoxRays& box) {
  const __m256d min_box_t = _mm256_mul_pd(_mm256_mul_pd(min_t, box.scale), _mm256_set1_pd(1 - 2 * traversal_slack));
  const __m128 rounded = _mm256_cvtpd_ps(min_box_t);
  const __m128i rounded_up = narrow_mask(_mm256_cmp_pd(_mm256_cvtps_pd(rounded), min_box_t, _CMP_GT_OQ));
  return _mm_castsi128_ps(_mm_add_epi32(_mm_castps_si128(rounded), rounded_up));
}

// make_four_box_rays for four rays with their own origins and min_t, lane by lane
// side by side: each lane gets make_box_ray_from's values (the same conversions and
// choices) and the brackets make_origin_brackets gives its origin.
// Returns the rays that may enter the tree (bit r: ray r): the others miss every child
// of the root, so their walks would end there.
unsigned make_four_own_origin_box_rays(const FourBoxRays& box, const __m256d* origin, __m256d min_t,
                                       const TreeBounds& bounds, BoxRay* box_rays) {
  alignas(16) float near_of[3][lanes], far_of[3][lanes], inverse_of[3][lanes];
  int positive_bits[3];
  const __m128 min_thresholds = four_min_thresholds(min_t, box);
  // The slab test of Avx2BoxTest on the tree's bounds, one ray per lane. The bounds
  // hold every root child, so each near bound is no later and each far bound no
  // earlier than that child's; float subtraction and multiplication are monotonic, so
  // a ray this test drops has no live root child. (The exit starts at +inf, not at a
  // plane hit's threshold: that can only keep more rays.)
  __m128 entry = min_thresholds, exit = _mm_set1_ps(std::numeric_limits<float>::infinity());
  for (int axis = 0; axis < 3; ++axis) {
    __m128 below, above;
    four_origin_brackets(origin[axis], below, above);
    const FourSlabs slabs = four_slabs(box, axis);
    const __m128 positive_lanes = _mm_castsi128_ps(narrow_mask(slabs.positive));
    positive_bits[axis] = _mm256_movemask_pd(slabs.positive);
    // (As make_box_ray_from: the near bracket is the one that makes the entry no later.)
    const __m128 near = _mm_blendv_ps(below, above, positive_lanes), far = _mm_blendv_ps(above, below, positive_lanes);
    _mm_store_ps(near_of[axis], near);
    _mm_store_ps(far_of[axis], far);
    _mm_store_ps(inverse_of[axis], slabs.inverse);
    const __m128 lower = _mm_set1_ps(bounds.lower[axis]), upper = _mm_set1_ps(bounds.upper[axis]);
    const __m128 near_bound = _mm_blendv_ps(upper, lower, positive_lanes), far_bound = _mm_blendv_ps(lower, upper, positive_lanes);
    entry = _mm_max_ps(entry, _mm_mul_ps(_mm_sub_ps(near_bound, near), slabs.inverse));
    exit = _mm_min_ps(exit, _mm_mul_ps(_mm_sub_ps(far_bound, far), slabs.inverse));
  }
  const __m128 enters = _mm_cmp_ps(entry, _mm_mul_ps(exit, _mm_set1_ps(alive_factor)), _CMP_LE_OQ);
  alignas(16) float min_threshold[lanes];
  _mm_store_ps(min_threshold, min_thresholds);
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
  return static_cast<unsigned>(_mm_movemask_ps(enters));
}

}  // namespace

bool prepare_four_rays_avx2(const SceneBvh& bvh, const TreeBounds& bounds, const Ray* rays, const double* min_t,
                            TriangleRay* triangle_rays, Search* searches, BoxRay* box_rays, unsigned& entering) {
  if (bvh.nodes.empty() || !bvh.loose.empty()) return false;
  const __m256d origin[3] = {origins_along(rays, 0), origins_along(rays, 1), origins_along(rays, 2)};
  const __m256d min_t_vector = _mm256_loadu_pd(min_t);
  if (!four_origins_are_sound(bvh, origin[0], origin[1], origin[2], min_t_vector)) return false;
  FourBoxRays box;
  if (!prepare_four_rays_with(bvh, rays, min_t_vector, OwnPlaneNumerators(bvh, rays), triangle_rays, searches, box))
    return false;
  entering = make_four_own_origin_box_rays(box, origin, min_t_vector, bounds, box_rays);
  return true;
}

unsigned four_may_meet_tree_avx2(const TreeBounds& bounds, const Ray* rays, const double* min_t) {
  // Why the cull is sound. Each slab value (bound - o) * (1 / d) is computed with three
  // roundings, so it is within 3u (u = 2^-53) of its value relative to itself; the
  // values stay finite and normal-range for directions in [2^-500, 2^500] per
  // component and origins, bounds and min_t below 2^500 (subnormal products err by
  // 2^-1074 at most, which the absolute term covers). The entry (the largest near value
  // and min_t, which is exact) and the exit (the smallest far value) inherit those bounds.
  // A ray that meets the tree at some t >= min_t has true entry <= t <= true exit, so
  // computed entry - exit <= 3u (|entry| + |exit|), far below the slack: it stays.
  const __m256d sign = _mm256_set1_pd(-0.0), tiny = _mm256_set1_pd(0x1p-500), huge = _mm256_set1_pd(0x1p500);
  const __m256d low_t = _mm256_loadu_pd(min_t);
  __m256d checked = _mm256_and_pd(_mm256_cmp_pd(low_t, _mm256_setzero_pd(), _CMP_GE_OQ), _mm256_cmp_pd(low_t, huge, _CMP_LE_OQ));
  __m256d entry = low_t, exit = _mm256_set1_pd(std::numeric_limits<double>::infinity());
  for (int axis = 0; axis < 3; ++axis) {
    const __m256d o = origins_along(rays, axis), d = directions_along(rays, axis);
    const __m256d abs_d = _mm256_andnot_pd(sign, d);
    checked = _mm256_and_pd(checked, _mm256_and_pd(_mm256_cmp_pd(abs_d, tiny, _CMP_GE_OQ), _mm256_cmp_pd(abs_d, huge, _CMP_LE_OQ)));
    checked = _mm256_and_pd(checked, _mm256_cmp_pd(_mm256_andnot_pd(sign, o), huge, _CMP_LE_OQ));
    const __m256d inverse = _mm256_div_pd(_mm256_set1_pd(1.0), d);
    const __m256d t_lower = _mm256_mul_pd(_mm256_sub_pd(_mm256_set1_pd(bounds.lower[axis]), o), inverse);
    const __m256d t_upper = _mm256_mul_pd(_mm256_sub_pd(_mm256_set1_pd(bounds.upper[axis]), o), inverse);
    entry = _mm256_max_pd(entry, _mm256_min_pd(t_lower, t_upper));
    exit = _mm256_min_pd(exit, _mm256_max_pd(t_lower, t_upper));
  }
  // (Checked lanes hold finite values only; the others are kept whatever they hold.)
  const __m256d slack = _mm256_add_pd(
      _mm256_mul_pd(_mm256_set1_pd(0x1p-40), _mm256_add_pd(_mm256_andnot_pd(sign, entry), _mm256_andnot_pd(sign, exit))),
      _mm256_set1_pd(0x1p-900));
  const __m256d misses = _mm256_and_pd(checked, _mm256_cmp_pd(_mm256_sub_pd(entry, exit), slack, _CMP_GT_OQ));
  return static_cast<unsigned>(~_mm256_movemask_pd(misses)) & 0xfu;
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
  if (!origin.sound || bvh.nodes.empty() || !bvh.loose.empty() || !(min_t >= 0) || !(min_t <= 0x1p1000))
    return false;
  constexpr int count = large_bundle, groups = large_bundle / 8;
  TriangleRay triangle_rays[count];
  // The slab tests' values lane by lane, straight from the side-by-side set-up:
  // per lane what make_box_ray_from gives the ray (the same conversions).
  alignas(32) float inverse[3][count], min_threshold[count];
  int positive_bits[3] = {0, 0, 0}, y_bits = 0, z_bits = 0, swap_bits = 0;
  const __m256d min_t_vector = _mm256_set1_pd(min_t);
  SharedCornerRays wide;  // filled in only for wide_leaves
  for (int first = 0; first < count; first += lanes) {
    FourBoxRays box;
    if (!prepare_four_rays(bvh, origin, rays + first, min_t, triangle_rays + first, searches + first, box)) return false;
    if (wide_leaves) {
      _mm256_store_pd(wide.shear_x + first, box.shear[0]);
      _mm256_store_pd(wide.shear_y + first, box.shear[1]);
      _mm256_store_pd(wide.shear_z + first, box.shear[2]);
    }
    for (int axis = 0; axis < 3; ++axis) {
      const FourSlabs slabs = four_slabs(box, axis);
      positive_bits[axis] |= _mm256_movemask_pd(slabs.positive) << first;
      _mm_store_ps(inverse[axis] + first, slabs.inverse);
    }
    y_bits |= box.y_bits << first, z_bits |= box.z_bits << first, swap_bits |= box.swap_bits << first;
    _mm_store_ps(min_threshold + first, four_min_thresholds(min_t_vector, box));
  }
  constexpr int all = (1 << count) - 1;
  const auto uniform = [](int bits) { return bits == 0 || bits == all; };
  if (!uniform(positive_bits[0]) || !uniform(positive_bits[1]) || !uniform(positive_bits[2])) return false;
  // The slab choice every ray shares: make_box_ray_from's for a direction of these signs.
  BoxRay shared;
  const double direction[3] = {positive_bits[0] ? 1.0 : -1.0, positive_bits[1] ? 1.0 : -1.0, positive_bits[2] ? 1.0 : -1.0};
  make_box_ray_from(direction, direction, origin.below, origin.above, min_t, 0, shared);
  const SharedSlabTest<groups> slab_test(inverse, min_threshold, shared);
  const auto leaf_tests = make_leaf_tests(rays, triangle_rays, min_t, searches, std::make_index_sequence<count>());
  // Every ray starts at the origin bitwise (the caller checked) and none is parallel.
  const bool shared_corners = uniform(y_bits) && uniform(z_bits) && uniform(swap_bits);
  BundleLeafTest<count> leaf_test{leaf_tests.data(), shared_corners};
  if (shared_corners && wide_leaves) {
    wide.shared = &triangle_rays[0];
    wide.min_t = min_t;
    leaf_test.wide = &wide;
    leaf_test.searches = searches;
  }
  // (The thread's history is read and written once per bundle: a thread_local is slower
  // to reach than a local from a shared library, such as the Python module.)
  WideLeafHistory history = wide_leaf_history;
  leaf_test.history = &history;
  leaf_test.always_wide = wide_leaf_policy() == WideLeafPolicy::always;
  with_packets(bvh, [&](const auto* packets) { walk_bundle<count>(bvh, packets, searches, &slab_test, nullptr, leaf_test); });
  wide_leaf_history = history;
  return true;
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
