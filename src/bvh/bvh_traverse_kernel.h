#pragma once
// The BVH walk shared by the traversal kernels (private to the library). Each
// kernel file includes it with its own box test, compiled for its instruction set.

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "bvh_leaf.h"
#include "raycast/bvh.h"

namespace raycast::detail {

// The float form of a ray for the box tests (built in bvh_traverse.cpp).
struct BoxRay {
  float origin_near[3], origin_far[3], inverse[3];
  int near_offset[3], far_offset[3];  // floats from BvhNode::lower_x to the near / far bound
  float min_threshold;                // min_t scaled to box space, rounded down with slack
};

// Relative slack k on every float t comparison; see bvh_traverse.cpp.
inline constexpr double traversal_slack = 0x1p-20;
inline constexpr float alive_factor = 1.0f + 4 * static_cast<float>(traversal_slack);

namespace {

// The neighbouring floats of a finite float (bit arithmetic: no libm call per ray).
inline float next_float_up(float x) {
  if (x == 0) return std::numeric_limits<float>::denorm_min();
  const auto bits = std::bit_cast<std::uint32_t>(x);
  return std::bit_cast<float>(x > 0 ? bits + 1 : bits - 1);
}
inline float next_float_down(float x) { return -next_float_up(-x); }

// 2^e for |e| <= 1000, exactly.
inline double power_of_two(int e) { return std::bit_cast<double>(static_cast<std::uint64_t>(e + 1023) << 52); }

// The exponent e of a ray's box space (box t = 2^e exact t): that of its largest
// direction component, so that the scaled direction is below 2 in every component.
inline int box_exponent(double largest) {
  return static_cast<int>((std::bit_cast<std::uint64_t>(largest) >> 52) & 0x7ff) - 1023;
}

// Components of a scaled direction below this are treated as zero by the box test.
inline constexpr double box_zero = 0x1p-60;

// min_t in the box space of exponent, rounded down with the slack.
inline float box_min_threshold(double min_t, int exponent) {
  const double min_box_t = min_t * power_of_two(exponent) * (1 - 2 * traversal_slack);
  const float min_threshold = static_cast<float>(min_box_t);
  return static_cast<double>(min_threshold) > min_box_t ? next_float_down(min_threshold) : min_threshold;
}

// The float box-test form of a ray whose box t is 2^exponent times its exact t, from
// its scaled direction (direction * 2^-exponent) and the reciprocals of that
// (1.0 / scaled, computed by the caller: one at a time or side by side).
inline void make_box_ray_from(const double* scaled, const double* reciprocal, const float* below,
                              const float* above, double min_t, int exponent, BoxRay& r) {
  // The choices are made by indexing, not by branches: the signs of a random ray's
  // components are random, and the compiler turns these selects into jumps.
  for (int axis = 0; axis < 3; ++axis) {
    const double d = scaled[axis];
    const int zero = std::abs(d) < box_zero;
    const int positive = zero | (d > 0);
    const float inverses[2] = {static_cast<float>(reciprocal[axis]), 0x1p100f};
    r.inverse[axis] = inverses[zero];
    // Lower bound of the entry and upper bound of the exit, whichever way the ray goes.
    const float brackets[2] = {below[axis], above[axis]};
    r.origin_near[axis] = brackets[positive];
    r.origin_far[axis] = brackets[1 - positive];
    const int lower = 2 * axis * bvh_width;
    r.near_offset[axis] = lower + (1 - positive) * bvh_width;
    r.far_offset[axis] = lower + positive * bvh_width;
  }
  r.min_threshold = box_min_threshold(min_t, exponent);
}

// The same for one ray, with its own divisions.
inline void make_box_ray(const Ray& ray, const float* below, const float* above, double min_t, int exponent,
                         BoxRay& r) {
  const double to_unit = power_of_two(-exponent);
  double scaled[3], reciprocal[3];
  for (int axis = 0; axis < 3; ++axis) {
    scaled[axis] = ray.direction[axis] * to_unit;
    reciprocal[axis] = 1.0 / scaled[axis];
  }
  make_box_ray_from(scaled, reciprocal, below, above, min_t, exponent, r);
}

// The single-ray walk's box test may take each slab's t as one fused multiply-subtract,
// fma(bound, inverse, fl(origin * inverse)), instead of (bound - origin) * inverse (one
// operation fewer per slab) when this holds for the ray: every origin bracket within
// 32 * extent, with extent <= 2^15. Why that loses nothing: against the product of the
// rounded difference, the fused form differs by fl(o i)'s rounding, at most |o i| 2^-24
// in box t (its own rounding of the result is the relative error the slack already
// allows). In space, an error e in a slab's box t is e |d| along that axis (box t times
// the scaled direction d is the displacement), and |i d| <= 1 + 2^-23, so the slab plane
// moves by at most |o| 2^-24 (1 + 2^-23) <= 2^-19 extent (1 + 2^-22) (the limit below is
// 32 extent rounded to float, at most 2^-24 of it more): with the exact
// tests' 2^-24 extent, still inside the pad of 2^-18 extent. A component treated as
// zero has inverse 2^100, a power of two: fl(o i) is then exact and the fused t is the
// product's, with the same sign. And nothing overflows: |o|, the bounds (extent plus
// the pad) and 32 extent stay below 2^21, and inverses at most 2^100, so every product
// is below 2^121.
inline bool fused_box_test_is_sound(double extent, const BoxRay& r) {
  const float limit = extent <= 0x1p15 ? static_cast<float>(32 * extent) : 0.0f;
  bool within = true;
  for (int axis = 0; axis < 3; ++axis)
    within &= std::abs(r.origin_near[axis]) <= limit && std::abs(r.origin_far[axis]) <= limit;
  return within;
}

// A child waiting on the traversal stack, with its float entry t.
struct StackEntry {
  std::int32_t child;
  std::uint32_t count;  // > 0: a leaf of this many primitives
  float entry;
};

// Room for every child a walk of this tree can leave waiting (at most 7 siblings per
// level): a local array when the tree is shallow enough, the heap when it is not.
template <typename Entry, std::size_t local_size>
class TraversalStack {
 public:
  explicit TraversalStack(const SceneBvh& bvh) {
    const std::size_t capacity = static_cast<std::size_t>(bvh.max_depth) * (bvh_width - 1) + 1;
    if (capacity > local_size) {
      heap_.resize(capacity);
      data_ = heap_.data();
    }
  }
  TraversalStack(const TraversalStack&) = delete;
  TraversalStack& operator=(const TraversalStack&) = delete;
  Entry* data() { return data_; }

 private:
  Entry local_[local_size];
  std::vector<Entry> heap_;
  Entry* data_ = local_;
};

// Asks the memory system early for a child that a walk will open (or drop): the
// wait for a node or leaf that is not cached, not the tests, limits big meshes.
template <typename Packet>
inline void prefetch_child(const BvhNode* nodes, const Packet* packets, std::int32_t child, std::uint32_t count) {
  const char* first;
  std::size_t bytes;
  if (count == 0) {
    first = reinterpret_cast<const char*>(nodes + child);
    bytes = sizeof(BvhNode);
  } else {
    first = reinterpret_cast<const char*>(packets + child);
    bytes = sizeof(Packet) * (count & ~leaf_has_spheres);
  }
  for (std::size_t offset = 0; offset < bytes; offset += 64) __builtin_prefetch(first + offset);
}

// Pushes the children of `current` in mask onto the stack, sorted by their entry t
// above the entries already there (nearest on top), and asks for each one's memory.
template <typename Packet>
inline void push_live_children(const BvhNode& current, unsigned mask, const float* entries, StackEntry* stack,
                               int& size, const BvhNode* nodes, const Packet* packets) {
  const int first = size;
  while (mask != 0) {
    const int slot = __builtin_ctz(mask);
    mask &= mask - 1;
    const float entry = entries[slot];
    int k = size++;
    while (k > first && stack[k - 1].entry < entry) {
      stack[k] = stack[k - 1];
      --k;
    }
    stack[k] = {current.child[slot], current.count[slot], entry};
    // A waiting sibling is often opened (or its leaf tested) soon: fetch it meanwhile.
    prefetch_child(nodes, packets, current.child[slot], current.count[slot]);
  }
}

// Ordered depth-first traversal. BoxTest(node, best_threshold, entries) returns the
// bit mask of live children and writes their entry t; LeafTest(first, count) tests
// a leaf's packets (of the tree's packet type, from packets). Live children are
// visited nearest first; a waiting child is dropped when its entry exceeds the best hit.
template <typename Packet, typename BoxTest, typename LeafTest>
inline void traverse_with(const SceneBvh& bvh, const Packet* packets, Search& search, const BoxTest& box_test,
                          const LeafTest& leaf_test) {
  TraversalStack<StackEntry, 192> stack_room(bvh);
  StackEntry* stack = stack_room.data();
  int size = 0;
  const BvhNode* nodes = bvh.nodes.data();

  std::int32_t node = 0;
  while (true) {
    alignas(32) float entries[bvh_width];
    // The children's line is read only after the box test: ask for it now, so that a
    // node not yet cached costs one wait rather than two in a row.
    __builtin_prefetch(nodes[node].child);
    unsigned mask = box_test(nodes[node], search.best_threshold, entries);
    const BvhNode& current = nodes[node];
    StackEntry next{0, 0, 0};
    bool descend = false;
    if (mask != 0) {
      if ((mask & (mask - 1)) == 0) {
        const int slot = __builtin_ctz(mask);
        next = {current.child[slot], current.count[slot], entries[slot]};
      } else {
        // Push the live children sorted by entry, nearest on top, then take the top.
        push_live_children(current, mask, entries, stack, size, nodes, packets);
        next = stack[--size];
      }
      descend = true;
    }
    // Open `next`: a leaf is tested at once; then the nearest waiting child still alive.
    while (true) {
      if (descend) {
        if (next.count == 0) break;
        leaf_test(packets + next.child, next.count);
      }
      if (size == 0) return;
      next = stack[--size];
      descend = !(next.entry > search.best_threshold * alive_factor);
    }
    node = next.child;
  }
}


// Whether the float walk can vouch for rays from this origin, whatever their direction
// (the origin's half of the conditions at the top of bvh_traverse.cpp): finite, not too
// far from the scene for the box pad and the spheres' error.
inline bool origin_is_sound(const SceneBvh& bvh, const Eigen::Vector3d& origin) {
  if (!origin.allFinite()) return false;
  const double extent = bvh.extent;
  if (!(extent >= 0x1p-60 && extent <= 0x1p60)) return false;
  const double origin_size = origin.cwiseAbs().maxCoeff();
  if (origin_size > 0x1p20 * extent) return false;
  if (bvh.min_sphere_radius > 0) {
    const double reach = origin_size + extent;
    if (3 * reach * reach > 0x1p32 * extent * bvh.min_sphere_radius) return false;
  }
  return true;
}

// The direction's half: with a sound origin, whether the float walk can vouch for this
// ray (largest: its largest direction component in magnitude).
inline bool direction_is_sound(const Ray& ray, double min_t, double largest) {
  if (!ray.direction.allFinite()) return false;
  if (!(min_t >= 0) || !(min_t <= 0x1p1000)) return false;
  return largest >= 0x1p-1000 && largest <= 0x1p1000;
}

// A float's place in the order of all floats as an integer (-0 and +0 both at 0), and
// back: the floats k places up or down are that integer plus or minus k, without a
// branch on the sign (whether a ray's origin coordinate is negative is random).
// (The map is its own inverse; the sign is a mask, since the compiler makes a jump of
// a select here.)
inline std::int32_t flip_negative(std::int32_t x) {
  const std::int32_t negative = x >> 31;  // all ones when x < 0
  const std::int32_t flipped = static_cast<std::int32_t>(0x80000000u - static_cast<std::uint32_t>(x));
  return (x & ~negative) | (flipped & negative);
}
inline std::int32_t float_order(float x) { return flip_negative(std::bit_cast<std::int32_t>(x)); }
inline float float_at_order(std::int32_t order) { return std::bit_cast<float>(flip_negative(order)); }

// Floats strictly below and above each coordinate of a finite origin (|o| < 2^127): the
// slab bounds that can only widen a slab, whichever way a ray goes. The nearest float,
// then one float further, or two when the nearest is on the wrong side or equal.
inline void make_origin_brackets(const Eigen::Vector3d& origin, float* below, float* above) {
  for (int axis = 0; axis < 3; ++axis) {
    const double o = origin[axis];
    const float nearest = static_cast<float>(o);
    const std::int32_t order = float_order(nearest);
    const double rounded = static_cast<double>(nearest);
    below[axis] = float_at_order(order - 1 - static_cast<std::int32_t>(rounded >= o));
    above[axis] = float_at_order(order + 1 + static_cast<std::int32_t>(rounded <= o));
  }
}

// The numbers of rays a bundle traces together: four (2 x 2 pixels) or sixteen (4 x 4).
inline constexpr int small_bundle = 4;
inline constexpr int large_bundle = 16;

}  // namespace

// The nearest of bvh's planes that ray hits at t >= min_t, as first_hit finds it among
// the planes: intersect_plane's operations (the numerator precomputed in origin when
// from_origin, the ray starting there bit for bit: the same expression on the same
// operands), the earlier plane on equal t (planes are in object order). Its index in
// bvh.planes with t in best_t, or bvh.planes.size() when there is none.
inline std::size_t nearest_plane(const SceneBvh& bvh, const BvhOrigin& origin, const Ray& ray, bool from_origin,
                                 double min_t, double& best_t) {
  std::size_t best = bvh.planes.size();
  for (std::size_t p = 0; p < bvh.planes.size(); ++p) {
    const Plane& plane = bvh.planes[p].plane;
    const double denominator = ray.direction.dot(plane.normal);
    if (denominator == 0) continue;
    const double numerator = from_origin ? origin.plane_numerators[p] : (plane.point - ray.origin).dot(plane.normal);
    const double t = numerator / denominator;
    if (t >= min_t && (best == bvh.planes.size() || t < best_t)) best_t = t, best = p;
  }
  return best;
}

// Whether none of count rays, each starting at origin.origin bit for bit, can hit
// anything in the tree at t >= min_t: a conservative test of the whole bundle against
// the tree's box (bvh_traverse.cpp gives the argument). False whenever it cannot tell.
bool bundle_misses_tree(const BvhOrigin& origin, const Ray* rays, int count, double min_t);

// A bundle's directions bounded axis by axis: lo[a] and hi[a] are the least and greatest
// a-th component of its rays' directions (bit for bit what bundle_misses_tree takes from
// the rays), and finite says that every component of every direction is finite.
struct DirectionHull {
  double lo[3], hi[3];
  bool finite;
};

// bundle_misses_tree for rays starting at origin.origin whose directions the hull
// bounds (the test reads nothing else of them).
bool bundle_misses_tree(const BvhOrigin& origin, const DirectionHull& hull, double min_t);

// intersect_scene_bvh (from origin) for one run of sixteen rays that all start at
// origin.origin bit for bit and whose directions hull bounds, as the renderer's 4 x 4
// blocks of viewing rays do (the caller vouches for both): the same hits and refs,
// without checking the origins or taking the hull from the rays.
void intersect_viewing_block(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, const DirectionHull& hull,
                             double min_t, std::optional<PreliminaryHit>* hits, BvhTriangleRef* refs);

// The rays of a sixteen-ray bundle that share their origin bit for bit and their axis
// order (kx, ky, kz), none parallel, as the AVX-512 leaf test reads them: each ray's
// shears in its lane, and the origin and axis order they share from ray 0's triangle ray.
struct alignas(64) SharedCornerRays {
  double shear_x[large_bundle], shear_y[large_bundle], shear_z[large_bundle];
  const TriangleRay* shared;
  double min_t;
};

// The exact test of count packets from first for the active rays of such a bundle
// (bit r: ray r), eight rays per AVX-512 register, offering their hits to searches
// exactly as Avx2LeafTest does (only call when the CPU has AVX-512F; no spheres).
void test_shared_corner_leaf_avx512(const BvhPacket* first, std::uint32_t count, unsigned active,
                                    const SharedCornerRays& rays, Search* searches);
void test_shared_corner_leaf_avx512(const BvhFloatPacket* first, std::uint32_t count, unsigned active,
                                    const SharedCornerRays& rays, Search* searches);

// The walk with 8-wide AVX2 box tests (only call when the CPU has AVX2).
void traverse_avx2(const SceneBvh& bvh, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                   Search& search, const BoxRay& box_ray);

// The lanes of packet (bit k: lane k) whose triangle the exact test hits at t in
// [min_t, max_t] (the leaf tests' t bits; sphere lanes' bits mean nothing, unused lanes
// are never hit), four lanes side by side (AVX2 only).
unsigned packet_hits_within_avx2(const BvhPacket& packet, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                                 double max_t);
unsigned packet_hits_within_avx2(const BvhFloatPacket& packet, const Ray& ray, const TriangleRay& triangle_ray,
                                 double min_t, double max_t);

// A core's L2 cache on the machine measured: trees bigger than this wait for memory
// (interleaved walks, float corners: build_scene_bvh).
inline constexpr std::size_t walk_cache_bytes = std::size_t{2} << 20;

// Whether the tree is bigger than that, where walks wait for memory and interleaving
// several rays' walks pays; below it interleaving only adds work.
inline bool walks_wait_for_memory(const SceneBvh& bvh) { return bvh_memory_bytes(bvh) > walk_cache_bytes; }

// The most walks traverse_interleaved_avx2 has in flight at once.
inline constexpr int interleaved_rays = 12;

// traverse_avx2 for the count rays slots[0 .. count - 1] of the arrays (any origins and
// directions, each prepared by prepare_ray and needing its walk), up to
// interleaved_rays walks interleaved: the same answers, faster when the tree is too big
// for the caches, since while one ray waits for a node another works (AVX2 only).
void traverse_interleaved_avx2(const SceneBvh& bvh, int count, const int* slots, const Ray* rays,
                               const TriangleRay* triangle_rays, const double* min_t, Search* searches,
                               const BoxRay* box_rays);

// The box around a tree with nodes: its root's children's, in the nodes' float bounds
// (empty slots hold an inverted box, which min and max pass over).
struct TreeBounds {
  float lower[3], upper[3];
};
inline TreeBounds tree_bounds(const SceneBvh& bvh) {
  const BvhNode& root = bvh.nodes[0];
  const float* lower[3] = {root.lower_x, root.lower_y, root.lower_z};
  const float* upper[3] = {root.upper_x, root.upper_y, root.upper_z};
  TreeBounds bounds;
  for (int axis = 0; axis < 3; ++axis) {
    bounds.lower[axis] = *std::min_element(lower[axis], lower[axis] + bvh_width);
    bounds.upper[axis] = *std::max_element(upper[axis], upper[axis] + bvh_width);
  }
  return bounds;
}

// prepare_ray for four rays with their own origins and min_t, the divisions and plane
// tests side by side (AVX2 only): each ray gets exactly what prepare_ray gives it.
// entering gets the rays that need their walk (bit r: ray r): the others surely miss
// every child of the root (bounds: tree_bounds(bvh)), and their searches are finished.
// Returns false when some ray or the scene needs prepare_ray itself (an
// unsound origin or direction, a zero direction, min_t out of range, loose primitives,
// an empty tree); the outputs are then unfinished and prepare_ray must redo them.
bool prepare_four_rays_avx2(const SceneBvh& bvh, const TreeBounds& bounds, const Ray* rays, const double* min_t,
                            TriangleRay* triangle_rays, Search* searches, BoxRay* box_rays, unsigned& entering);

// Which of four rays may meet the tree's bounds at some t >= min_t (bit r: ray r), by a
// slab test in double with a slack far above its rounding errors, before any set-up
// (AVX2 only). A ray it leaves out meets no primitive of the tree; a ray with a tiny,
// huge or non-finite value (where the slack argument does not hold) is always in.
unsigned four_may_meet_tree_avx2(const TreeBounds& bounds, const Ray* rays, const double* min_t);

// The first hits of four rays (any origins, directions and min_t) in a scene of planes
// alone, side by side (AVX2 only): for each, intersect_plane on every plane, the nearest
// kept and the lower object on equal t, as intersect_scene_bvh finds it.
void nearest_planes_avx2(const SceneBvh& bvh, const Ray* rays, const double* min_t, std::optional<PreliminaryHit>* hits);

// prepare_ray for the rays of a bundle (count: small_bundle or large_bundle) that
// start at origin.origin bit for bit, with their divisions and plane tests side by
// side, four at a time (AVX2 only): each ray gets exactly what prepare_ray gives it.
// Returns false when a ray or the scene needs the general path (an unsound origin or
// direction, a zero direction, min_t out of range, loose primitives, an empty tree);
// the outputs are then unfinished and the general path must redo them.
bool prepare_shared_origin_bundle_avx2(const SceneBvh& bvh, const BvhOrigin& origin, int count, const Ray* rays,
                                       double min_t, TriangleRay* triangle_rays, Search* searches, BoxRay* box_rays);

// prepare_shared_origin_bundle_avx2 and traverse_bundle_avx2 for large_bundle rays that
// start at origin.origin bit for bit, in one: the slab tests are laid out lane by lane
// straight from the side-by-side set-up, never as per-ray box rays. Returns false,
// before any walking, when the rays need the general path (as prepare_shared_origin_bundle_avx2)
// or do not go the same way along every axis; the searches must then be redone.
// With wide_leaves (only on a CPU with AVX-512F), leaves that most of the rays reach
// take test_shared_corner_leaf_avx512.
bool trace_large_shared_origin_bundle_avx2(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, double min_t,
                                           Search* searches, bool wide_leaves);

// The walk of a bundle of count rays (small_bundle or large_bundle) together, each
// with its own box tests, thresholds and leaf tests (AVX2 only): every node is
// fetched once for the whole bundle.
void traverse_bundle_avx2(const SceneBvh& bvh, int count, const Ray* rays, const TriangleRay* triangle_rays,
                          double min_t, Search* searches, const BoxRay* box_rays);

// The traversal kernels, best first: avx512 is the avx2 walk with AVX-512 leaf tests
// for sixteen-ray bundles of viewing rays.
enum class TraversalKernel { avx512, avx2, generic };

// Whether this build and CPU can run a kernel.
bool traversal_kernel_available(TraversalKernel kernel);

// Makes the fast path use no kernel better than `kernel` (for tests, which check
// that every kernel gives the same answers; not for production use). Call with
// TraversalKernel::avx512 to restore the default (the best available).
void limit_traversal_kernel(TraversalKernel kernel);

// The kernel the fast path runs now: the best the CPU offers within the limit.
TraversalKernel active_traversal_kernel();

// When build_scene_bvh stores float corners (BvhFloatPacket) for a scene whose every
// triangle corner is a float: when its double packets would exceed walk_cache_bytes
// (big_trees, the default: there the walks wait for memory, and half the bytes pays;
// below it the widening cost the 1k benchmark scene's arbitrary rays 2-3%), whenever
// it can (whenever_exact), or never. The answers are the same either way; tests set
// the other policies to check that.
enum class FloatCorners { big_trees, whenever_exact, never };
void set_float_corners(FloatCorners policy);

// Whether that kernel is a SIMD one, whose AVX2 packet tests the queries' leaves use too.
inline bool simd_kernel_active() {
#ifdef RAYCAST_HAVE_SIMD_KERNELS
  return active_traversal_kernel() != TraversalKernel::generic;
#else
  return false;
#endif
}

// When the avx512 kernel's bundles take the AVX-512 leaf test: wherever it pays for a
// leaf's rays, but only while most of the thread's recent bundle leaves are such
// (adaptive, the default), or at every such leaf (always: for tests, which must reach
// it whatever the scene). The answers are the same either way.
enum class WideLeafPolicy { adaptive, always };
void set_wide_leaf_policy(WideLeafPolicy policy);
WideLeafPolicy wide_leaf_policy();

// The walk with plain scalar box tests, for any x86-64 (or other) CPU.
void traverse_generic(const SceneBvh& bvh, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                      Search& search, const BoxRay& box_ray);

}  // namespace raycast::detail
