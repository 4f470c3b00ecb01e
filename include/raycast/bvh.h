#pragma once
// The fast path: an 8-wide bounding volume hierarchy over a scene's bounded
// primitives (mesh triangles, triangle objects, spheres), with planes beside it.
// It answers first-hit queries exactly as first_hit() does, bit for bit: float
// boxes only decide where to look (conservatively), and every candidate is
// tested with the exact double-precision test of the reference path.

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <new>
#include <optional>
#include <span>
#include <type_traits>
#include <utility>
#include <vector>

#include "raycast/first_hit.h"
#include "raycast/plane.h"
#include "raycast/ray.h"
#include "raycast/scene.h"

namespace raycast {

// The number of children of a BVH node.
inline constexpr int bvh_width = 8;

// One node: the float boxes of up to 8 children in structure-of-arrays layout
// (one SIMD load per bound), each rounded outward so that it encloses its
// primitives, and what each child is.
struct alignas(64) BvhNode {
  float lower_x[bvh_width], upper_x[bvh_width];
  float lower_y[bvh_width], upper_y[bvh_width];
  float lower_z[bvh_width], upper_z[bvh_width];
  std::int32_t child[bvh_width];   // inner child: node index; leaf: first packet
  std::uint32_t count[bvh_width];  // 0 for an inner child (or an empty slot), else the leaf's packets
                                   // (| leaf_has_spheres)
};

// A bounded primitive with the double data its exact test reads.
struct BvhPrimitive {
  double a[3], b[3], c[3];  // triangle corners; for a sphere a is the centre and b[0] the radius
  std::int32_t object;      // index into Scene::objects
  std::int32_t triangle;    // mesh triangle index, -1 for a triangle object, sphere_marker for a sphere
};

// BvhPrimitive::triangle of a sphere.
inline constexpr std::int32_t sphere_marker = -2;

// The number of primitives in a BvhPacket.
inline constexpr int bvh_packet_width = 4;

// Up to four primitives of one leaf, in structure-of-arrays layout so that one
// 4-wide double SIMD test evaluates the exact triangle test on all of them.
// A triangle's corners are stored in canonical_corner_order (triangle.h), the
// order the exact test reads them in; SceneBvh::corner_orders gives the listed order back.
// Unused lanes hold a triangle with three equal corners, which no ray hits.
// Corner is double, or float in a big tree whose every triangle corner is a float
// value (BvhFloatPacket): float to double is exact, so the tests read the same
// doubles from half the memory.
template <typename Corner>
struct alignas(4 * sizeof(Corner)) BasicBvhPacket {
  Corner a[3][bvh_packet_width], b[3][bvh_packet_width], c[3][bvh_packet_width];  // [axis][lane]
  std::int32_t object[bvh_packet_width];    // -1 in unused lanes
  std::int32_t triangle[bvh_packet_width];  // as BvhPrimitive::triangle
};
using BvhPacket = BasicBvhPacket<double>;
using BvhFloatPacket = BasicBvhPacket<float>;

// How a lane's corners were reordered: canonical corner k (packet a, b, c) is
// listed corner (order >> 2 k) & 3. This value keeps the listed order (spheres, unused lanes).
inline constexpr std::uint8_t identity_corner_order = 0 | 1 << 2 | 2 << 4;

// BvhNode::count of a leaf: its packets, with this bit set when one of them holds a sphere.
inline constexpr std::uint32_t leaf_has_spheres = 1u << 31;

// A plane object, tested beside the tree because it has no box.
struct BvhPlane {
  Plane plane;
  std::int32_t object;
};

namespace detail {
// Storage for the arrays that the walks read (bvh_memory.cpp): from the heap below
// huge_page_array_bytes; from there on mapped on its own, 2 MiB-aligned, with transparent
// huge pages asked for (madvise) over its whole 2 MiB pages. A walk of a big tree reads
// nodes and packets all over hundreds of megabytes, and with 4 KiB pages nearly every one
// of those reads also misses the TLB (Embree asks for huge pages by default on Linux too).
// The price is paid at build time: a huge page's first touch zeroes 2 MiB at once, which
// the build's writes then meet cold. (The build's own arrays, read once or twice each,
// keep the heap.)
inline constexpr std::size_t huge_page_array_bytes = std::size_t{4} << 20;
struct WalkedArrayStorage {
  static void* allocate(std::size_t bytes, std::size_t alignment);
  static void free(void* storage, std::size_t bytes, std::size_t alignment) noexcept;
};
}  // namespace detail

// An allocator whose vectors leave new elements of trivial types unwritten
// (default- rather than value-initialised): the build's big arrays are written in
// parallel, and zeroing them first would be a serial pass over all their pages.
// Storage, when given, says where the arrays live (else std::allocator's heap).
template <typename T, typename Storage = void>
struct DefaultInitAllocator : std::allocator<T> {
  using value_type = T;
  template <typename U>
  struct rebind {
    using other = DefaultInitAllocator<U, Storage>;
  };
  DefaultInitAllocator() = default;
  template <typename U>
  DefaultInitAllocator(const DefaultInitAllocator<U, Storage>&) noexcept {}
  T* allocate(std::size_t n) {
    if constexpr (std::is_void_v<Storage>) {
      return std::allocator<T>::allocate(n);
    } else {
      if (n > std::numeric_limits<std::size_t>::max() / sizeof(T)) throw std::bad_array_new_length();
      return static_cast<T*>(Storage::allocate(n * sizeof(T), alignof(T)));
    }
  }
  void deallocate(T* storage, std::size_t n) noexcept {
    if constexpr (std::is_void_v<Storage>)
      std::allocator<T>::deallocate(storage, n);
    else
      Storage::free(storage, n * sizeof(T), alignof(T));
  }
  template <typename U>
  void construct(U* place) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(place)) U;
  }
  template <typename U, typename... Args>
  void construct(U* place, Args&&... args) {
    ::new (static_cast<void*>(place)) U(std::forward<Args>(args)...);
  }
  template <typename U>
  bool operator==(const DefaultInitAllocator<U, Storage>&) const noexcept {
    return true;
  }
};

// The allocator of the arrays that the walks read (the nodes and the packets): huge pages
// for the big ones.
template <typename T>
using WalkedArrayAllocator = DefaultInitAllocator<T, detail::WalkedArrayStorage>;

// A tree's nodes, on the walked arrays' storage.
using BvhNodes = std::vector<BvhNode, WalkedArrayAllocator<BvhNode>>;

// The acceleration structure of one scene.
struct SceneBvh {
  BvhNodes nodes;                         // nodes[0] is the root; empty when nothing is bounded
  // The tree's primitives, in leaf order, in one of two forms: float_packets when every
  // triangle corner is a float (meshes read from STL, PLY or float32 arrays; a sphere's
  // doubles are kept as bits) and the double packets would exceed 2 MiB (a core's L2,
  // where walks wait for memory), else packets (double corners). The other is empty;
  // with_packets hands the one in use to a walk.
  std::vector<BvhPacket, WalkedArrayAllocator<BvhPacket>> packets;
  std::vector<BvhFloatPacket, WalkedArrayAllocator<BvhFloatPacket>> float_packets;
  std::vector<std::uint8_t, DefaultInitAllocator<std::uint8_t>> corner_orders;  // per lane (4 packet + lane): how its listed corners were reordered
  std::size_t primitive_count = 0;        // boxed primitives in the packets
  std::vector<BvhPlane> planes;           // unbounded primitives, tested for every ray
  std::vector<BvhPrimitive> loose;        // bounded primitives tested for every ray (non-finite data),
                                          // corners in canonical order
  double extent = 0;            // largest |coordinate| of any boxed primitive
  double min_sphere_radius = 0; // smallest boxed sphere radius, 0 when there is none
  int max_depth = 0;            // levels of nodes, which bounds the traversal stack
};

// Calls visit with the tree's packets (a const BvhPacket* or a const BvhFloatPacket*)
// and returns what it returns: the walks are written once, for either form.
template <typename Visit>
decltype(auto) with_packets(const SceneBvh& bvh, Visit&& visit) {
  if (!bvh.float_packets.empty()) return visit(bvh.float_packets.data());
  return visit(bvh.packets.data());
}

// The number of packets in the tree (of either form).
inline std::size_t packet_count(const SceneBvh& bvh) { return bvh.packets.size() + bvh.float_packets.size(); }

// Builds the BVH of a scene with a parallel binned-SAH build (oneTBB). Triangles
// with two identical corners are left out: the exact test can never hit them.
SceneBvh build_scene_bvh(const Scene& scene);

// The nearest hit with t >= min_t, exactly what first_hit(scene, ray, min_t)
// finds before its normal: same object, triangle and t bits, same tie rule
// (the smallest (t, object, triangle)). Complete it with complete_hit().
std::optional<PreliminaryHit> intersect_scene_bvh(const SceneBvh& bvh, const Ray& ray,
                                                  double min_t);

// The first hits of many rays, hits[k] for rays[k] with min_t[k], each exactly what
// intersect_scene_bvh returns for it; faster for incoherent rays into big trees: the
// walks of several rays are interleaved, so that their waits for memory overlap.
// Throws std::invalid_argument when the spans' sizes differ.
void intersect_scene_bvh(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> min_t,
                         std::span<std::optional<PreliminaryHit>> hits);

// Where a first hit's triangle is in the tree: its packet and lane; packet is null when
// the hit is not a triangle in the tree (a plane, a sphere, a loose primitive, a miss).
struct BvhTriangleRef {
  const void* packet = nullptr;  // a BvhPacket or a BvhFloatPacket, as the tree holds them
  int lane = 0;
  // The same place: for a triangle in the tree, the same triangle (so the same normal bits).
  friend bool operator==(const BvhTriangleRef&, const BvhTriangleRef&) = default;
};

// The corners of the triangle at ref (packet not null), in the scene's listed order: the
// scene's own corners bit for bit, read from the packet (already in cache after the hit)
// rather than from the mesh.
std::array<Eigen::Vector3d, 3> listed_corners(const SceneBvh& bvh, BvhTriangleRef ref);

// The batch form with each hit's place in the tree (refs[k] for rays[k]), so that a
// caller can complete the hits (normal, barycentrics) from the tree's corners.
void intersect_scene_bvh(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> min_t,
                         std::span<std::optional<PreliminaryHit>> hits, std::span<BvhTriangleRef> refs);

// The first hits of four rays at once, each exactly what intersect_scene_bvh
// returns for it; faster when the rays are coherent (neighbouring pixels), since
// the bundle fetches each node once and tests it for all four.
std::array<std::optional<PreliminaryHit>, 4> intersect_scene_bvh4(const SceneBvh& bvh,
                                                                   const std::array<Ray, 4>& rays,
                                                                   double min_t);

// What the fast path computes once for all rays from one origin (a camera's eye),
// so that bundles of viewing rays need not redo it: make_bvh_origin builds it.
struct BvhOrigin {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // the origin, bit for bit
  bool sound = false;                                // the float walk can vouch for rays from here
  float below[3] = {0, 0, 0}, above[3] = {0, 0, 0};  // floats strictly below / above each coordinate
  std::vector<double> plane_numerators;              // (point - origin) . normal of each of bvh.planes
  // The tree's box (its root's children's) minus the origin, each coordinate rounded, for
  // bundles that surely miss the whole tree; culls false when there is nothing to test
  // against (an empty tree, loose primitives, an origin that is not sound).
  bool culls = false;
  double box_lower[3] = {0, 0, 0}, box_upper[3] = {0, 0, 0};
};

// The per-origin values of a scene BVH's fast path for rays from origin.
BvhOrigin make_bvh_origin(const SceneBvh& bvh, const Eigen::Vector3d& origin);

// intersect_scene_bvh4 with the origin's values precomputed: the same answers,
// faster when the four rays start at origin.origin bit for bit (other rays are
// traced as intersect_scene_bvh4 traces them).
std::array<std::optional<PreliminaryHit>, 4> intersect_scene_bvh4(const SceneBvh& bvh, const BvhOrigin& origin,
                                                                   const std::array<Ray, 4>& rays,
                                                                   double min_t);

// The complete first hits of rays (normals included) into hits[k] for rays[k]:
// exactly what first_hit(scene, ray, min_t) returns for each (bvh built from
// scene). Rays from origin.origin go through the tree sixteen (then four) at a
// time, so give neighbouring viewing rays in runs (a 4 x 4 block of pixels is a
// good run); any rays are accepted. Faster than completing intersect_scene_bvh4's
// hits with complete_hit: a triangle's normal comes from the corners the leaf test
// has just read, not from the scene. Throws std::invalid_argument when hits is shorter than rays.
void first_hits_bvh(const Scene& scene, const SceneBvh& bvh, const BvhOrigin& origin, std::span<const Ray> rays,
                    double min_t, std::span<std::optional<Hit>> hits);

// The same with each hit's place in the tree (refs[k] for rays[k]; see BvhTriangleRef).
void first_hits_bvh(const Scene& scene, const SceneBvh& bvh, const BvhOrigin& origin, std::span<const Ray> rays,
                    double min_t, std::span<std::optional<Hit>> hits, std::span<BvhTriangleRef> refs);

// first_hits_bvh's searches without the normals: hits[k] and refs[k] for rays[k], each
// exactly what intersect_scene_bvh returns for it, traced as first_hits_bvh traces them
// (runs of sixteen, then four, from origin.origin). For callers that need a normal only
// where a ray's triangle differs from its neighbour's (hit_normal gives it). Throws
// std::invalid_argument when hits or refs is shorter than rays.
void intersect_scene_bvh(const SceneBvh& bvh, const BvhOrigin& origin, std::span<const Ray> rays, double min_t,
                         std::span<std::optional<PreliminaryHit>> hits, std::span<BvhTriangleRef> refs);

// The normal of a hit that the tree found (ref: its place, as the searches above give it):
// the same bits as complete_hit's, from the packet's corners for a triangle in the tree.
Eigen::Vector3d hit_normal(const Scene& scene, const SceneBvh& bvh, const Ray& ray, const PreliminaryHit& hit,
                           BvhTriangleRef ref);

// Bytes held by the acceleration structure (nodes, primitives, lists).
std::size_t bvh_memory_bytes(const SceneBvh& bvh);

}  // namespace raycast
