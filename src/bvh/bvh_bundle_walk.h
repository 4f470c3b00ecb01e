#pragma once
// The parts of the AVX2 walk (private to the library): the box and leaf tests, the
// side-by-side set-up of four rays and the walk of a bundle. Included by
// bvh_traverse_avx2.cpp (built with -mavx2) and by bvh_bundle_avx512.cpp (built with
// -mavx512f), whose bundle walk holds sixteen rays' values in one register where the
// AVX2 build holds them in two; everything here has internal linkage, so the two
// builds never mix.

#include <immintrin.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "bvh_traverse_kernel.h"

namespace raycast::detail {

namespace {

// The slab test of all 8 children of a node against one ray.
struct Avx2BoxTest {
  __m256 origin_near[3], origin_far[3], inverse[3];
  int near_offset[3], far_offset[3];
  __m256 min_threshold;

  explicit Avx2BoxTest(const BoxRay& r) {
    for (int axis = 0; axis < 3; ++axis) {
      origin_near[axis] = _mm256_set1_ps(r.origin_near[axis]);
      origin_far[axis] = _mm256_set1_ps(r.origin_far[axis]);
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
      entry = _mm256_max_ps(entry, _mm256_mul_ps(_mm256_sub_ps(near, origin_near[axis]), inverse[axis]));
      exit = _mm256_min_ps(exit, _mm256_mul_ps(_mm256_sub_ps(far, origin_far[axis]), inverse[axis]));
    }
    const __m256 alive = _mm256_cmp_ps(entry, _mm256_mul_ps(exit, _mm256_set1_ps(alive_factor)), _CMP_LE_OQ);
    _mm256_store_ps(entries, _mm256_blendv_ps(_mm256_set1_ps(std::numeric_limits<float>::infinity()), entry, alive));
    return static_cast<unsigned>(_mm256_movemask_ps(alive));
  }
};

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

  void operator()(const BvhPacket* first, std::uint32_t count) const {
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

  RelativePacket relative_packet(const BvhPacket& p) const {
    const __m256d origin_x = _mm256_broadcast_sd(&r.origin[r.kx]), origin_y = _mm256_broadcast_sd(&r.origin[r.ky]),
                  origin_z = _mm256_broadcast_sd(&r.origin[r.kz]);
    return {_mm256_sub_pd(_mm256_load_pd(p.a[r.kx]), origin_x), _mm256_sub_pd(_mm256_load_pd(p.a[r.ky]), origin_y),
            _mm256_sub_pd(_mm256_load_pd(p.a[r.kz]), origin_z), _mm256_sub_pd(_mm256_load_pd(p.b[r.kx]), origin_x),
            _mm256_sub_pd(_mm256_load_pd(p.b[r.ky]), origin_y), _mm256_sub_pd(_mm256_load_pd(p.b[r.kz]), origin_z),
            _mm256_sub_pd(_mm256_load_pd(p.c[r.kx]), origin_x), _mm256_sub_pd(_mm256_load_pd(p.c[r.ky]), origin_y),
            _mm256_sub_pd(_mm256_load_pd(p.c[r.kz]), origin_z)};
  }

  // The rest of the watertight test on one packet, from its relative corners, and the offers
  // (only for a ray that is not parallel).
  void test_relative(const BvhPacket& p, const RelativePacket& q, bool spheres) const {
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
    unsigned mask = 0;
    __m256d t = zero;
    if (_mm256_movemask_pd(rejected) != 0xf) {
      const __m256d t_scaled = _mm256_add_pd(
          _mm256_add_pd(_mm256_mul_pd(u, _mm256_mul_pd(shear_z, a_kz)), _mm256_mul_pd(v, _mm256_mul_pd(shear_z, b_kz))),
          _mm256_mul_pd(w, _mm256_mul_pd(shear_z, c_kz)));
      t = _mm256_div_pd(t_scaled, determinant);
      const __m256d accepted = _mm256_andnot_pd(rejected, _mm256_cmp_pd(t, min_t_vector, _CMP_GE_OQ));
      mask = static_cast<unsigned>(_mm256_movemask_pd(accepted));
    }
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

// A bundle's rays' float values in the walk, one lane per ray, and masks of its lanes:
// eight rays in one AVX2 register; sixteen in two, or in one AVX-512 register where
// this header is built for AVX-512F. Every operation is lane by lane (the horizontal
// ones take an exact minimum or maximum), so both widths give the same values.
template <int lanes>
struct BundleLanes;

template <>
struct BundleLanes<8> {
  using Values = __m256;
  using Mask = __m256;
  static Values all(float x) { return _mm256_set1_ps(x); }
  static Values load(const float* p) { return _mm256_loadu_ps(p); }
  static Values mul(Values a, Values b) { return _mm256_mul_ps(a, b); }
  static Values min(Values a, Values b) { return _mm256_min_ps(a, b); }
  static Values max(Values a, Values b) { return _mm256_max_ps(a, b); }
  static Mask at_most(Values a, Values b) { return _mm256_cmp_ps(a, b, _CMP_LE_OQ); }
  static Mask both(Mask a, Mask b) { return _mm256_and_ps(a, b); }
  static unsigned bits(Mask m) { return static_cast<unsigned>(_mm256_movemask_ps(m)); }
  static Mask of_bits(unsigned active) {
    const __m256i bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    const __m256i mine = _mm256_and_si256(_mm256_set1_epi32(static_cast<int>(active & 0xff)), bit);
    return _mm256_castsi256_ps(_mm256_cmpeq_epi32(mine, bit));
  }
  // a where mask is set, else otherwise.
  static Values where(Mask mask, Values a, Values otherwise) { return _mm256_blendv_ps(otherwise, a, mask); }
  // Lane r from first[8 r] (a column of a row-major table eight floats wide).
  static Values column(const float* first) {
    return _mm256_i32gather_ps(first, _mm256_setr_epi32(0, 8, 16, 24, 32, 40, 48, 56), 4);
  }
  static float smallest(Values x) {
    __m128 low = _mm_min_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    low = _mm_min_ps(low, _mm_movehl_ps(low, low));
    return _mm_cvtss_f32(_mm_min_ss(low, _mm_movehdup_ps(low)));
  }
  static float largest(Values x) {
    __m128 high = _mm_max_ps(_mm256_castps256_ps128(x), _mm256_extractf128_ps(x, 1));
    high = _mm_max_ps(high, _mm_movehl_ps(high, high));
    return _mm_cvtss_f32(_mm_max_ss(high, _mm_movehdup_ps(high)));
  }
};

#ifdef __AVX512F__
template <>
struct BundleLanes<16> {
  using Values = __m512;
  using Mask = __mmask16;
  static Values all(float x) { return _mm512_set1_ps(x); }
  static Values load(const float* p) { return _mm512_loadu_ps(p); }
  static Values mul(Values a, Values b) { return _mm512_mul_ps(a, b); }
  // (The zero-masked forms with every lane on are the plain vminps / vmaxps; GCC 12's
  // -Wmaybe-uninitialized flags the plain intrinsics.)
  static Values min(Values a, Values b) { return _mm512_maskz_min_ps(0xffff, a, b); }
  static Values max(Values a, Values b) { return _mm512_maskz_max_ps(0xffff, a, b); }
  static Mask at_most(Values a, Values b) { return _mm512_cmp_ps_mask(a, b, _CMP_LE_OQ); }
  static Mask both(Mask a, Mask b) { return static_cast<Mask>(a & b); }
  static unsigned bits(Mask m) { return m; }
  static Mask of_bits(unsigned active) { return static_cast<Mask>(active); }
  static Values where(Mask mask, Values a, Values otherwise) { return _mm512_mask_blend_ps(mask, otherwise, a); }
  static Values column(const float* first) {
    const __m512i rows = _mm512_setr_epi32(0, 8, 16, 24, 32, 40, 48, 56, 64, 72, 80, 88, 96, 104, 112, 120);
    return _mm512_i32gather_ps(rows, first, 4);
  }
  static float smallest(Values x) { return _mm512_reduce_min_ps(x); }
  static float largest(Values x) { return _mm512_reduce_max_ps(x); }
};
#else
template <>
struct BundleLanes<16> {
  using Half = BundleLanes<8>;
  struct Values {
    __m256 low, high;  // rays 0-7 and 8-15
  };
  using Mask = Values;
  static Values all(float x) { return {Half::all(x), Half::all(x)}; }
  static Values load(const float* p) { return {Half::load(p), Half::load(p + 8)}; }
  static Values mul(Values a, Values b) { return {Half::mul(a.low, b.low), Half::mul(a.high, b.high)}; }
  static Values min(Values a, Values b) { return {Half::min(a.low, b.low), Half::min(a.high, b.high)}; }
  static Values max(Values a, Values b) { return {Half::max(a.low, b.low), Half::max(a.high, b.high)}; }
  static Mask at_most(Values a, Values b) { return {Half::at_most(a.low, b.low), Half::at_most(a.high, b.high)}; }
  static Mask both(Mask a, Mask b) { return {Half::both(a.low, b.low), Half::both(a.high, b.high)}; }
  static unsigned bits(Mask m) { return Half::bits(m.low) | Half::bits(m.high) << 8; }
  static Mask of_bits(unsigned active) { return {Half::of_bits(active), Half::of_bits(active >> 8)}; }
  static Values where(Mask mask, Values a, Values otherwise) {
    return {Half::where(mask.low, a.low, otherwise.low), Half::where(mask.high, a.high, otherwise.high)};
  }
  static Values column(const float* first) { return {Half::column(first), Half::column(first + 64)}; }
  static float smallest(Values x) { return Half::smallest(Half::min(x.low, x.high)); }
  static float largest(Values x) { return Half::largest(Half::max(x.low, x.high)); }
};
#endif

// The lanes a bundle of bundle_size rays uses (8 or 16).
template <int bundle_size>
inline constexpr int bundle_lanes = bundle_size <= 8 ? 8 : 16;

// One child waiting in the bundle walk: each ray's entry t, one lane per ray.
template <int lanes>
struct alignas(64) Waiting {
  typename BundleLanes<lanes>::Values entry;  // lane r: ray r's entry, +inf where it does not enter the child
  std::int32_t child;
  std::uint32_t count;  // > 0: a leaf of this many packets
  float key;            // the smallest entry: the bundle's visiting order
};

// The box tests of a bundle whose rays share the origin's float brackets and go the
// same way along every axis (neighbouring viewing rays, nearly always): the bound
// minus origin differences are the same for all of them, so a node is tested child
// by child with every ray in one set of lanes, and a first interval test over the
// bundle's range of reciprocals skips the children that no ray can enter.
template <int lanes>
struct SharedSlabTest {
  using Lanes = BundleLanes<lanes>;
  int near_offset[3], far_offset[3];
  float origin_near[3], origin_far[3];
  typename Lanes::Values inverse[3], min_threshold;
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
    alignas(64) float values[3][lanes], minimum[lanes];
    for (int r = 0; r < lanes; ++r) {
      const BoxRay& ray = box_rays[r < count ? r : 0];  // spare lanes copy ray 0 (never active)
      for (int axis = 0; axis < 3; ++axis) values[axis][r] = ray.inverse[axis];
      minimum[r] = ray.min_threshold;
    }
    set_lanes(values, minimum);
  }

  // The same from the rays' values laid out lane by lane (every lane a ray of the
  // bundle), and the slab choice they all share.
  SharedSlabTest(const float (&values)[3][lanes], const float (&minimum)[lanes], const BoxRay& shared) {
    for (int axis = 0; axis < 3; ++axis) {
      near_offset[axis] = shared.near_offset[axis], far_offset[axis] = shared.far_offset[axis];
      origin_near[axis] = shared.origin_near[axis], origin_far[axis] = shared.origin_far[axis];
    }
    set_lanes(values, minimum);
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

  // One child against every ray: lane by lane Avx2BoxTest's operations on the same
  // operands, so the same entries and the same verdicts (mask: the rays that enter).
  // +inf where a ray does not enter the child or is not among the live lanes.
  typename Lanes::Values entries(const float* near, const float* far, typename Lanes::Values best,
                                 typename Lanes::Mask live, unsigned& mask) const {
    typename Lanes::Values entry = min_threshold, exit = best;
    for (int axis = 0; axis < 3; ++axis) {
      entry = Lanes::max(entry, Lanes::mul(Lanes::all(near[8 * axis]), inverse[axis]));
      exit = Lanes::min(exit, Lanes::mul(Lanes::all(far[8 * axis]), inverse[axis]));
    }
    const typename Lanes::Mask alive = Lanes::both(Lanes::at_most(entry, Lanes::mul(exit, Lanes::all(alive_factor))), live);
    mask = Lanes::bits(alive);
    return Lanes::where(alive, entry, Lanes::all(std::numeric_limits<float>::infinity()));
  }

 private:
  // The per-lane reciprocals and thresholds, and their bundle-wide extremes in every lane.
  void set_lanes(const float (&values)[3][lanes], const float (&minimum)[lanes]) {
    for (int axis = 0; axis < 3; ++axis) {
      inverse[axis] = Lanes::load(values[axis]);
      lowest_inverse[axis] = _mm256_set1_ps(Lanes::smallest(inverse[axis]));
      highest_inverse[axis] = _mm256_set1_ps(Lanes::largest(inverse[axis]));
    }
    min_threshold = Lanes::load(minimum);
    lowest_min_threshold = _mm256_set1_ps(Lanes::smallest(min_threshold));
  }
};

// The ordered walk of a bundle of up to 16 rays (one float lane each): every node is
// fetched once for the whole bundle; each ray keeps its
// own entries, thresholds and hits. A child waits with every ray's entry (+inf for
// rays that do not enter it, which therefore never open it) and is opened for the
// rays whose best hit does not rule it out; leaves are tested at once for those rays.
// Nodes are opened with slab_test when the rays share slabs, else with each ray's
// own box_tests (exactly one of the two is given).
template <int bundle_size, typename LeafTest>
void walk_bundle(const SceneBvh& bvh, const Search* searches, const SharedSlabTest<bundle_lanes<bundle_size>>* slab_test,
                 const Avx2BoxTest* box_tests, const LeafTest& leaf_test) {
  constexpr int lanes = bundle_lanes<bundle_size>;
  using Lanes = BundleLanes<lanes>;
  using Values = typename Lanes::Values;
  static_assert(bundle_size <= 16, "an active mask of 16 bits");
  // Per ray, the largest entry still worth opening: best t (box space, rounded up)
  // times the slack factor, kept finite so that +inf entries never pass.
  alignas(64) float thresholds[lanes] = {};
  Values best, limit;
  float highest_best = 0;  // the largest best threshold of the bundle
  const auto load_limits = [&] {
    highest_best = 0;
    for (int r = 0; r < bundle_size; ++r) {
      thresholds[r] = searches[r].best_threshold;
      highest_best = std::max(highest_best, thresholds[r]);
    }
    best = Lanes::load(thresholds);
    limit = Lanes::min(Lanes::mul(best, Lanes::all(alive_factor)), Lanes::all(std::numeric_limits<float>::max()));
  };

  TraversalStack<Waiting<lanes>, 128> stack_room(bvh);
  Waiting<lanes>* stack = stack_room.data();
  int size = 0;
  const BvhNode* nodes = bvh.nodes.data();
  const BvhPacket* packets = bvh.packets.data();
  load_limits();
  std::int32_t node = 0;
  unsigned active = (1u << bundle_size) - 1;
  // Pushes a child whose entries are filled in, keeping the children pushed since
  // `first` sorted with the nearest on top (key: the least entry).
  const auto push = [&](Waiting<lanes>& item, const BvhNode& current, int slot, int first) {
    item.child = current.child[slot], item.count = current.count[slot], item.key = Lanes::smallest(item.entry);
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
    const typename Lanes::Mask live = Lanes::of_bits(active);
    const int first = size;
    while (any != 0) {
      const int slot = __builtin_ctz(any);
      any &= any - 1;
      Waiting<lanes> item;
      unsigned entering;
      item.entry = slab_test->entries(&near_of[0][slot], &far_of[0][slot], best, live, entering);
      if (entering != 0) push(item, current, slot, first);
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
        _mm256_store_ps(entries[r], _mm256_set1_ps(std::numeric_limits<float>::infinity()));
    }
    const int first = size;
    while (any != 0) {
      const int slot = __builtin_ctz(any);
      any &= any - 1;
      // Column slot: every ray's entry into this child.
      Waiting<lanes> item;
      item.entry = Lanes::column(&entries[0][slot]);
      push(item, current, slot, first);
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
      const Waiting<lanes>& next = stack[--size];
      active = Lanes::bits(Lanes::at_most(next.entry, limit));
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

  // Whether the AVX-512 test is the cheaper for these active rays: it tests four
  // triangles (one register each) per group of eight with a live ray, the AVX2 test
  // one register of four triangles per live ray.
  static bool wide_pays(unsigned active) {
    const int groups_live = ((active & 0xff) != 0) + ((active >> 8) != 0);
    return __builtin_popcount(active) > 4 * groups_live;
  }

  void operator()(const BvhPacket* first, std::uint32_t count, unsigned active) const {
    if (wide != nullptr && !(count & leaf_has_spheres) && wide_pays(active)) {
      test_shared_corner_leaf_avx512(first, count, active, *wide, searches);
      return;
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
  using SlabTest = SharedSlabTest<bundle_lanes<bundle_size>>;
  if (SlabTest::applies(box_rays, bundle_size)) {
    const SlabTest slab_test(box_rays, bundle_size);
    walk_bundle<bundle_size>(bvh, searches, &slab_test, nullptr, leaf_test);
  } else {
    const Avx2BoxTest box_tests[bundle_size] = {Avx2BoxTest(box_rays[index])...};
    walk_bundle<bundle_size>(bvh, searches, nullptr, box_tests, leaf_test);
  }
}


// trace_large_shared_origin_bundle_avx2 (bvh_traverse_kernel.h), for either build.
inline bool trace_large_shared_origin_bundle(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, double min_t,
                                           Search* searches, bool wide_leaves) {
  if (!origin.sound || bvh.nodes.empty() || !bvh.loose.empty() || !(min_t >= 0) || !(min_t <= 0x1p1000))
    return false;
  constexpr int count = large_bundle;
  TriangleRay triangle_rays[count];
  // The slab tests' values lane by lane, straight from the side-by-side set-up:
  // per lane what make_box_ray_from gives the ray (the same conversions).
  alignas(32) float inverse[3][count], min_threshold[count];
  int positive_bits[3] = {0, 0, 0}, y_bits = 0, z_bits = 0, swap_bits = 0;
  const __m256d sign = _mm256_set1_pd(-0.0), zero = _mm256_setzero_pd(), tiny = _mm256_set1_pd(box_zero);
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
      const __m256d d = box.scaled[axis];
      const __m256d is_zero = _mm256_cmp_pd(_mm256_andnot_pd(sign, d), tiny, _CMP_LT_OQ);
      const __m256d positive = _mm256_or_pd(is_zero, _mm256_cmp_pd(d, zero, _CMP_GT_OQ));
      positive_bits[axis] |= _mm256_movemask_pd(positive) << first;
      // (An all-ones mask is a negative NaN: narrowed to float it keeps the sign bit blendv reads.)
      const __m128 reciprocal = _mm256_cvtpd_ps(box.reciprocal[axis]);
      _mm_store_ps(inverse[axis] + first,
                   _mm_blendv_ps(reciprocal, _mm_set1_ps(0x1p100f), _mm256_cvtpd_ps(is_zero)));
    }
    y_bits |= box.y_bits << first, z_bits |= box.z_bits << first, swap_bits |= box.swap_bits << first;
    for (int r = 0; r < lanes; ++r) min_threshold[first + r] = box_min_threshold(min_t, box.exponents[r]);
  }
  constexpr int all = (1 << count) - 1;
  const auto uniform = [](int bits) { return bits == 0 || bits == all; };
  if (!uniform(positive_bits[0]) || !uniform(positive_bits[1]) || !uniform(positive_bits[2])) return false;
  // The slab choice every ray shares: make_box_ray_from's for a direction of these signs.
  BoxRay shared;
  const double direction[3] = {positive_bits[0] ? 1.0 : -1.0, positive_bits[1] ? 1.0 : -1.0, positive_bits[2] ? 1.0 : -1.0};
  make_box_ray_from(direction, direction, origin.below, origin.above, min_t, 0, shared);
  const SharedSlabTest<count> slab_test(inverse, min_threshold, shared);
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
  walk_bundle<count>(bvh, searches, &slab_test, nullptr, leaf_test);
  return true;
}

}  // namespace

}  // namespace raycast::detail
