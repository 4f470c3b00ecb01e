#pragma once
// The exact leaf tests of the fast path (private to the library).
//
// leaf_triangle_t is intersect_triangle (src/triangle.cpp) with the
// per-ray part (axis choice and shear constants) hoisted out and the per-triangle
// part (putting the corners in canonical order) done once, when the BVH is built:
// every remaining operation is the same double operation, on the same operands,
// in the same order, and the build forbids FMA contraction, so the result is the
// same bits. tests/bvh_test.cpp checks this on random and adversarial inputs.

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <type_traits>
#include <utility>

#include "raycast/bvh.h"
#include "raycast/sphere.h"
#include "raycast/triangle.h"

namespace raycast::detail {

// The ray-dependent constants of the watertight triangle test.
struct TriangleRay {
  double origin[3];
  int kx, ky, kz;
  double shear_x, shear_y, shear_z;
  bool parallel;  // d[kz] == 0: the direction is zero and no triangle is hit
};

// The search state of one ray: the best hit so far and, for the float traversal,
// its t scaled to box space and rounded up with the slack (see bvh_traverse.cpp).
// Plain fields rather than std::optional keep the hot loop in registers.
struct Search {
  bool found = false;
  double best_t = 0;
  int best_object = -1;
  int best_triangle = -1;
  float best_threshold = std::numeric_limits<float>::infinity();
  double threshold_scale = 1;  // t_scale * (1 + 2 slack)
  // Where the best hit's corners are when it is a boxed triangle (else null): its
  // normal is computed from them, already in cache, rather than from the scene.
  const void* best_packet = nullptr;  // a BvhPacket or BvhFloatPacket, as the tree holds them
  int best_lane = 0;
};

// Internal linkage for the functions: this header is compiled into kernels built
// for different instruction sets, whose inline copies must never be merged by the linker.
namespace {


// The axis order of the test given kz (the direction's largest component): kx and ky
// follow it cyclically, swapped when d[kz] < 0 (intersect_triangle's rule).
// (Looked up, not branched on: for random rays the choice is random.)
inline void set_triangle_axes(TriangleRay& r, int kz, bool negative) {
  static constexpr int axes[3][2][2] = {{{1, 2}, {2, 1}}, {{2, 0}, {0, 2}}, {{0, 1}, {1, 0}}};  // [kz][negative]: kx, ky
  r.kx = axes[kz][negative][0], r.ky = axes[kz][negative][1], r.kz = kz;
}

// The origin and axis order of the test exactly as intersect_triangle chooses them
// (the largest |d[k]|, the first on ties), written in place (building a copy and
// moving it costs store-forwarding stalls per ray).
inline void choose_triangle_axes(const Ray& ray, TriangleRay& r) {
  const Eigen::Vector3d& d = ray.direction;
  for (int k = 0; k < 3; ++k) r.origin[k] = ray.origin[k];
  const double magnitude[3] = {std::abs(d[0]), std::abs(d[1]), std::abs(d[2])};
  int kz = magnitude[1] > magnitude[0];
  kz += (magnitude[2] > magnitude[kz]) * (2 - kz);
  r.parallel = d[kz] == 0;
  set_triangle_axes(r, kz, d[kz] < 0);
}

// Axis choice and shear exactly as intersect_triangle computes them.
inline void make_triangle_ray(const Ray& ray, TriangleRay& r) {
  choose_triangle_axes(ray, r);
  const Eigen::Vector3d& d = ray.direction;
  r.shear_x = d[r.kx] / d[r.kz];
  r.shear_y = d[r.ky] / d[r.kz];
  r.shear_z = 1.0 / d[r.kz];
}

// The same, returned by value (for tests).
inline TriangleRay make_triangle_ray(const Ray& ray) {
  TriangleRay r;
  make_triangle_ray(ray, r);
  return r;
}

// Reorders a triangle's corners into canonical_corner_order, the order the leaf
// tests read them in, and returns that order as SceneBvh::corner_orders stores it
// (spheres are left as they are).
inline std::uint8_t put_in_canonical_order(BvhPrimitive& p) {
  if (p.triangle == sphere_marker) return identity_corner_order;
  const double* listed[3] = {p.a, p.b, p.c};
  const auto point = [](const double* x) { return Eigen::Vector3d(x[0], x[1], x[2]); };
  const std::array<int, 3> order = canonical_corner_order(point(listed[0]), point(listed[1]), point(listed[2]));
  BvhPrimitive sorted = p;
  double* corners[3] = {sorted.a, sorted.b, sorted.c};
  for (int k = 0; k < 3; ++k) std::copy_n(listed[order[k]], 3, corners[k]);
  p = sorted;
  return static_cast<std::uint8_t>(order[0] | order[1] << 2 | order[2] << 4);
}

// The watertight test of one triangle whose corners are in canonical order, as
// intersect_triangle, before the min_t check: its t, or NaN where
// intersect_triangle rejects the triangle outright.
// (NaN never passes t >= min_t, so the caller's check completes the reference test.)
inline double leaf_triangle_t(const double a[3], const double b[3], const double c[3], const TriangleRay& r) {
  constexpr double miss = std::numeric_limits<double>::quiet_NaN();
  if (r.parallel) return miss;
  const int kx = r.kx, ky = r.ky, kz = r.kz;
  const double a_kx = a[kx] - r.origin[kx], a_ky = a[ky] - r.origin[ky], a_kz = a[kz] - r.origin[kz];
  const double b_kx = b[kx] - r.origin[kx], b_ky = b[ky] - r.origin[ky], b_kz = b[kz] - r.origin[kz];
  const double c_kx = c[kx] - r.origin[kx], c_ky = c[ky] - r.origin[ky], c_kz = c[kz] - r.origin[kz];
  const double ax = a_kx - r.shear_x * a_kz;
  const double ay = a_ky - r.shear_y * a_kz;
  const double bx = b_kx - r.shear_x * b_kz;
  const double by = b_ky - r.shear_y * b_kz;
  const double cx = c_kx - r.shear_x * c_kz;
  const double cy = c_ky - r.shear_y * c_kz;
  const double u = cx * by - cy * bx;
  const double v = ax * cy - ay * cx;
  const double w = bx * ay - by * ax;
  // The reference's (u < 0 || v < 0 || w < 0) && (u > 0 || v > 0 || w > 0) and
  // determinant == 0 rejections, evaluated without branches (same truth values).
  const bool negative = (u < 0) | (v < 0) | (w < 0);
  const bool positive = (u > 0) | (v > 0) | (w > 0);
  const double determinant = u + v + w;
  const double t_scaled = u * (r.shear_z * a_kz) + v * (r.shear_z * b_kz) + w * (r.shear_z * c_kz);
  const double t = t_scaled / determinant;
  return ((negative & positive) | (determinant == 0)) ? miss : t;
}

// intersect_triangle's answer from the copy above, for a triangle with its corners
// as listed (put into canonical order first, as the build does): t when it is >= min_t.
inline std::optional<double> intersect_leaf_triangle(const BvhPrimitive& listed, const TriangleRay& r, double min_t) {
  BvhPrimitive p = listed;
  put_in_canonical_order(p);
  const double t = leaf_triangle_t(p.a, p.b, p.c, r);
  if (t >= min_t) return t;
  return std::nullopt;
}

// Any boxed primitive's exact test (triangle corners in canonical order): its t >= min_t,
// or NaN. Spheres call intersect_sphere itself.
inline double leaf_primitive_t(const BvhPrimitive& p, const Ray& ray, const TriangleRay& r, double min_t) {
  if (p.triangle == sphere_marker) {
    const auto t = intersect_sphere(Sphere{{p.a[0], p.a[1], p.a[2]}, p.b[0]}, ray, min_t);
    return t ? *t : std::numeric_limits<double>::quiet_NaN();
  }
  return leaf_triangle_t(p.a, p.b, p.c, r);
}

// A sphere in a float packet's lane: its centre and radius, which a float cannot hold,
// are kept bit for bit, each double's two halves in two of the lane's nine float slots
// (the lane's triangle test reads them as floats too; its answer is never used).
template <typename FloatPacket>  // BvhFloatPacket, const or not
inline auto sphere_slots(FloatPacket& packet, int lane) {
  return std::array{&packet.a[0][lane], &packet.a[1][lane], &packet.a[2][lane], &packet.b[0][lane],
                    &packet.b[1][lane], &packet.b[2][lane], &packet.c[0][lane], &packet.c[1][lane]};
}
inline void put_sphere(BvhFloatPacket& packet, int lane, const BvhPrimitive& sphere) {
  const double values[4] = {sphere.a[0], sphere.a[1], sphere.a[2], sphere.b[0]};
  const auto slots = sphere_slots(packet, lane);
  for (int k = 0; k < 4; ++k) {
    const auto bits = std::bit_cast<std::uint64_t>(values[k]);
    *slots[2 * k] = std::bit_cast<float>(static_cast<std::uint32_t>(bits));
    *slots[2 * k + 1] = std::bit_cast<float>(static_cast<std::uint32_t>(bits >> 32));
  }
}
// (Out of line: rare, and kept out of the leaf tests' hot code.)
[[gnu::noinline, gnu::cold]] inline BvhPrimitive sphere_in_lane(const BvhFloatPacket& packet, int lane) {
  const auto slots = sphere_slots(packet, lane);
  double values[4];
  for (int k = 0; k < 4; ++k)
    values[k] = std::bit_cast<double>(std::uint64_t{std::bit_cast<std::uint32_t>(*slots[2 * k])} |
                                      std::uint64_t{std::bit_cast<std::uint32_t>(*slots[2 * k + 1])} << 32);
  BvhPrimitive p{};
  for (int axis = 0; axis < 3; ++axis) p.a[axis] = values[axis];
  p.b[0] = values[3];
  p.object = packet.object[lane];
  p.triangle = sphere_marker;
  return p;
}

// One lane of a packet (of either corner type) as a primitive.
template <typename Packet>
inline BvhPrimitive packet_lane(const Packet& packet, int lane) {
  if constexpr (std::is_same_v<Packet, BvhFloatPacket>)
    if (packet.triangle[lane] == sphere_marker) return sphere_in_lane(packet, lane);
  BvhPrimitive p;
  for (int axis = 0; axis < 3; ++axis) {
    p.a[axis] = packet.a[axis][lane];
    p.b[axis] = packet.b[axis][lane];
    p.c[axis] = packet.c[axis][lane];
  }
  p.object = packet.object[lane];
  p.triangle = packet.triangle[lane];
  return p;
}

// The smallest float >= x for x >= 0 (thresholds that must not shrink), without
// a branch: whether the nearest float fell below x is random from ray to ray.
// (Only the float walk reads the result, and it has min_t >= 0, so t >= 0.)
inline float round_up_to_float(double x) {
  const float f = static_cast<float>(x);
  const auto below = static_cast<std::uint32_t>(static_cast<double>(f) < x);
  return std::bit_cast<float>(std::bit_cast<std::uint32_t>(f) + below);
}

// Offers one exact hit (t >= min_t) to the search; triangle < 0 means a sphere or
// a triangle object. It wins when it comes first in the exhaustive order: nearer,
// or as near and earlier among objects, then triangles. Branch-free: whether a
// hit beats the best is random from ray to ray.
// packet and lane locate a boxed triangle's corners (null for anything else).
inline void offer(Search& search, double t, int object, int triangle, const void* packet = nullptr,
                  int lane = 0) {
  triangle = triangle < 0 ? -1 : triangle;
  const bool better = (!search.found | (t < search.best_t) |
                      ((t == search.best_t) & ((object < search.best_object) |
                                               ((object == search.best_object) & (triangle < search.best_triangle)))));
  search.found = true;
  search.best_t = better ? t : search.best_t;
  search.best_object = better ? object : search.best_object;
  search.best_triangle = better ? triangle : search.best_triangle;
  search.best_packet = better ? packet : search.best_packet;
  search.best_lane = better ? lane : search.best_lane;
  const float threshold = round_up_to_float(t * search.threshold_scale);
  search.best_threshold = better ? threshold : search.best_threshold;
}

// Tests count primitives from first and offers their hits.
inline void test_primitives(const BvhPrimitive* first, std::uint32_t count, const Ray& ray,
                            const TriangleRay& triangle_ray, double min_t, Search& search) {
  for (std::uint32_t k = 0; k < count; ++k) {
    const BvhPrimitive& p = first[k];
    const double t = leaf_primitive_t(p, ray, triangle_ray, min_t);
    if (t >= min_t) offer(search, t, p.object, p.triangle);
  }
}

// Tests count packets from first lane by lane (the portable leaf test) and offers their hits.
template <typename Packet>
inline void test_packets(const Packet* first, std::uint32_t count, const Ray& ray,
                         const TriangleRay& triangle_ray, double min_t, Search& search) {
  for (std::uint32_t k = 0; k < count; ++k)
    for (int lane = 0; lane < bvh_packet_width; ++lane) {
      if (first[k].object[lane] < 0) continue;  // unused lane
      const BvhPrimitive p = packet_lane(first[k], lane);
      const double t = leaf_primitive_t(p, ray, triangle_ray, min_t);
      const bool sphere = p.triangle == sphere_marker;
      if (t >= min_t) offer(search, t, p.object, p.triangle, sphere ? nullptr : first + k, lane);
    }
}

}  // namespace
}  // namespace raycast::detail
