#pragma once
// The pieces of the BVH build shared by its files (private to the library):
// bvh_refs.cpp (primitive references), bvh_sah.cpp (binned-SAH binary tree),
// bvh_collapse.cpp (8-wide nodes and packets), bvh_build.cpp (the whole build).

#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "raycast/bvh.h"

namespace raycast::detail {

inline constexpr float build_infinity = std::numeric_limits<float>::infinity();

// Leaf cost of n primitives: the packet tests they take.
constexpr float packet_cost(int n) { return static_cast<float>((n + bvh_packet_width - 1) / bvh_packet_width); }

// An axis-aligned float box. Left unset when declared (a trivial type, so that the
// build's array of references is not written once before its parallel fill): start
// from empty() to grow one.
struct Box {
  std::array<float, 3> lower, upper;

  static constexpr Box empty() {
    return {{build_infinity, build_infinity, build_infinity}, {-build_infinity, -build_infinity, -build_infinity}};
  }

  void grow(const Box& other) {
    for (int k = 0; k < 3; ++k) {
      lower[k] = std::min(lower[k], other.lower[k]);
      upper[k] = std::max(upper[k], other.upper[k]);
    }
  }
  void grow(const std::array<float, 3>& point) {
    for (int k = 0; k < 3; ++k) {
      lower[k] = std::min(lower[k], point[k]);
      upper[k] = std::max(upper[k], point[k]);
    }
  }
  // Half the surface area, or 0 for an empty box.
  float half_area() const {
    const float dx = upper[0] - lower[0], dy = upper[1] - lower[1], dz = upper[2] - lower[2];
    if (!(dx >= 0)) return 0;
    return dx * dy + dy * dz + dz * dx;
  }
};

// A primitive during the build: its box and where it is in the scene.
struct PrimitiveRef {
  Box box;
  std::int32_t object;    // -1: dropped (never hit); loose_code(object): non-finite, tested for every ray
  std::int32_t triangle;  // as BvhPrimitive::triangle

  std::array<float, 3> centroid() const {
    return {0.5f * (box.lower[0] + box.upper[0]), 0.5f * (box.lower[1] + box.upper[1]),
            0.5f * (box.lower[2] + box.upper[2])};
  }
};
// The build's references, left unwritten when allocated (see Box).
using PrimitiveRefs = std::vector<PrimitiveRef, DefaultInitAllocator<PrimitiveRef>>;

// PrimitiveRef::object of a loose primitive of this object (and back: the same map).
inline constexpr std::int32_t loose_code(std::int32_t object) { return -2 - object; }

// A binary node during the build: a leaf when count > 0.
struct BuildNode {
  Box box = Box::empty();
  std::int32_t left = -1, right = -1;
  std::int32_t first = 0, count = 0;
};

// The largest float <= x and the smallest float >= x (x not NaN): the nearest float f,
// moved one step when it lies on the wrong side. Without branches: whether it does and
// the sign of a coordinate are random, and a box's six roundings mispredicted often. A
// step down is bits - 1 for a positive f and bits + 1 for a negative one (-0 included:
// it steps to -denorm_min, std::nextafter's answer); +0 never steps down, since an x below
// zero rounds to -0, and -0 never steps up.
inline float round_down(double x) {
  const float f = static_cast<float>(x);
  const auto bits = std::bit_cast<std::int32_t>(f);
  const std::int32_t toward_minus_infinity = -((bits >> 31) | 1);  // -1 for f >= +0, +1 for f <= -0
  const std::int32_t step = -static_cast<std::int32_t>(static_cast<double>(f) > x);  // all ones or zero
  return std::bit_cast<float>(bits + (toward_minus_infinity & step));
}
inline float round_up(double x) {
  const float f = static_cast<float>(x);
  const auto bits = std::bit_cast<std::int32_t>(f);
  const std::int32_t toward_plus_infinity = (bits >> 31) | 1;
  const std::int32_t step = -static_cast<std::int32_t>(static_cast<double>(f) < x);
  return std::bit_cast<float>(bits + (toward_plus_infinity & step));
}

// A leaf of the wide tree: its references and where its packets go.
struct LeafRecord {
  std::int32_t first_ref, ref_count, first_packet;
  std::int32_t node, slot;
};

// The exact-test data of one bounded primitive of the scene.
BvhPrimitive primitive_at(const Scene& scene, std::int32_t object, std::int32_t triangle);

// Asks the memory system for what primitive_at will read of a mesh triangle: its corner
// indices, or (corners, once the indices have come) its three vertices.
void prefetch_primitive(const Scene& scene, std::int32_t object, std::int32_t triangle, bool corners);

// References to the scene's bounded primitives in object order (mesh triangles
// in index order), boxes rounded outward but not yet padded; planes go to
// bvh.planes, non-finite primitives to bvh.loose, never-hit triangles nowhere.
PrimitiveRefs make_refs(const Scene& scene, SceneBvh& bvh);

// Frees the nodes of a binary tree (allocated, not all constructed).
struct BuildNodesDeleter {
  std::size_t capacity;
  void operator()(BuildNode* nodes) const { std::allocator<BuildNode>().deallocate(nodes, capacity); }
};

// The nodes of a binary tree; node 0 is the root.
using BuildNodes = std::unique_ptr<BuildNode[], BuildNodesDeleter>;

// Builds the binary tree over refs with a parallel binned SAH, reordering refs
// so that every leaf is a contiguous range of them; box bounds every ref's box and
// centroids every ref's centroid.
BuildNodes build_binary_tree(PrimitiveRefs& refs, const Box& box, const Box& centroids);

// A leaf the collapse split in two: its halves' records in the leaf list.
struct LeafSplit {
  std::size_t left, right;
};

// Collapses the binary tree into 8-wide nodes: each wide node takes its binary
// node's children and keeps opening the largest inner one until it has 8, then (when
// split_leaves_into_free_slots) splits its largest leaves of more than one packet into
// free slots. Leaves get consecutive packet ranges, listed in leaves to be filled later;
// the split leaves (each half listed with the whole leaf's references) in splits.
BvhNodes collapse(const BuildNode* binary, bool split_leaves_into_free_slots, int& max_depth,
                  std::vector<LeafRecord>& leaves, std::vector<LeafSplit>& splits);

// Divides each split leaf's references (reordered within its range) between its
// halves, and sets the halves' records and boxes.
void split_leaves(PrimitiveRefs& refs, BvhNodes& nodes, std::vector<LeafRecord>& leaves,
                  const std::vector<LeafSplit>& splits);

// Writes one primitive into a packet lane.
template <typename Packet>
void set_lane(Packet& packet, int lane, const BvhPrimitive& p);

}  // namespace raycast::detail
