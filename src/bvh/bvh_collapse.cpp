// The wide tree of the build: the binary tree collapsed into 8-wide nodes, and
// the packets its leaves point to.

#include <algorithm>
#include <array>
#include <type_traits>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "bvh_build_parts.h"
#include "bvh_leaf.h"

namespace raycast::detail {

namespace {

// A child slot of a wide node being made: a binary node (inner or leaf), or one half of
// a binary leaf split in two (its references are divided later: split_leaves).
struct Slot {
  Box box;
  int binary;                // the binary node
  std::int32_t first, count;  // a leaf's references (count > 0)
  int partner = -1;           // a half: the other half's slot
};

// Sets child slot's box in node.
void set_child_box(BvhNode& node, std::size_t slot, const Box& box) {
  node.lower_x[slot] = box.lower[0], node.upper_x[slot] = box.upper[0];
  node.lower_y[slot] = box.lower[1], node.upper_y[slot] = box.upper[1];
  node.lower_z[slot] = box.lower[2], node.upper_z[slot] = box.upper[2];
}

}  // namespace

// Collapses the binary tree into 8-wide nodes: each wide node takes its binary
// node's children and keeps opening the largest inner one until it has 8; when asked,
// slots still free then take halves of its largest leaves of more than one packet (one
// packet each, smaller boxes: the bundle walks test fewer packets per ray). Leaves get
// consecutive packet ranges, filled later; splits lists the halves, for split_leaves.
BvhNodes collapse(const BuildNode* binary, bool split_leaves_into_free_slots, int& max_depth,
                  std::vector<LeafRecord>& leaves, std::vector<LeafSplit>& splits) {
  BvhNodes wide;
  max_depth = 0;
  struct Pending {
    int binary, wide, depth;
  };
  std::vector<Pending> stack;
  wide.emplace_back();
  stack.push_back({0, 0, 1});
  std::int32_t packets = 0;
  const auto slot_of = [&](int b) { return Slot{binary[b].box, b, binary[b].first, binary[b].count}; };
  while (!stack.empty()) {
    const Pending pending = stack.back();
    stack.pop_back();
    max_depth = std::max(max_depth, pending.depth);

    std::array<Slot, bvh_width> children;  // (a fixed array: one wide node per pass, no allocation)
    int child_count = 0;
    // Opens, while a slot is free, the widest child that can_open allows (open(k) does it).
    const auto fill = [&](const auto& can_open, const auto& open) {
      while (child_count < bvh_width) {
        int widest = -1;
        float widest_area = -1;
        for (int k = 0; k < child_count; ++k)
          if (can_open(children[k]) && children[k].box.half_area() > widest_area)
            widest = k, widest_area = children[k].box.half_area();
        if (widest < 0) return;
        open(widest);
      }
    };
    if (binary[pending.binary].count > 0) {
      children[child_count++] = slot_of(pending.binary);  // a root that is a leaf
    } else {
      children[child_count++] = slot_of(binary[pending.binary].left);
      children[child_count++] = slot_of(binary[pending.binary].right);
      fill([](const Slot& child) { return child.count == 0; },
           [&](int k) {
             const BuildNode& opened = binary[children[k].binary];
             children[k] = slot_of(opened.left);
             children[child_count++] = slot_of(opened.right);
           });
    }
    if (split_leaves_into_free_slots)
      fill([](const Slot& child) {
             return child.partner < 0 && child.count > bvh_packet_width && child.count <= 2 * bvh_packet_width;
           },
           [&](int k) {
             children[k].partner = child_count;
             children[child_count] = children[k];
             children[child_count++].partner = k;
           });

    BvhNode node;
    for (int slot = 0; slot < bvh_width; ++slot) {
      node.lower_x[slot] = node.lower_y[slot] = node.lower_z[slot] = build_infinity;
      node.upper_x[slot] = node.upper_y[slot] = node.upper_z[slot] = -build_infinity;
      node.child[slot] = 0;
      node.count[slot] = 0;
    }
    std::array<std::size_t, bvh_width> record_of{};
    for (int slot = 0; slot < child_count; ++slot) {
      // (A half keeps its whole leaf's box until split_leaves narrows it.)
      const Slot& child = children[slot];
      set_child_box(node, static_cast<std::size_t>(slot), child.box);
      if (child.count > 0) {
        const auto packet_count = static_cast<std::int32_t>(child.partner >= 0 ? 1 : packet_cost(child.count));
        node.child[slot] = packets;
        node.count[slot] = static_cast<std::uint32_t>(packet_count);
        record_of[static_cast<std::size_t>(slot)] = leaves.size();
        leaves.push_back({child.first, child.count, packets, pending.wide, slot});
        packets += packet_count;
      } else {
        node.child[slot] = static_cast<std::int32_t>(wide.size());
        wide.emplace_back();
        stack.push_back({child.binary, node.child[slot], pending.depth + 1});
      }
    }
    for (int slot = 0; slot < child_count; ++slot)
      if (children[slot].partner > slot)
        splits.push_back({record_of[static_cast<std::size_t>(slot)],
                          record_of[static_cast<std::size_t>(children[slot].partner)]});
    wide[pending.wide] = node;
  }
  wide.shrink_to_fit();
  return wide;
}

// Divides each split leaf's references between its two halves: sorted by centroid along
// its box's longest axis (an insertion sort: stable, so the order is always the same, and
// no allocation for eight), cut where the two halves' boxes sum least in area with at
// most one packet each; each half's record and box in its node then say which. Each leaf
// is its own: in parallel, the same whatever the threads.
void split_leaves(PrimitiveRefs& refs, BvhNodes& nodes, std::vector<LeafRecord>& leaves,
                  const std::vector<LeafSplit>& splits) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, splits.size(), 1024), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t s = range.begin(); s != range.end(); ++s) {
      LeafRecord& left = leaves[splits[s].left];
      LeafRecord& right = leaves[splits[s].right];
      const int n = left.ref_count;
      PrimitiveRef* const first = refs.data() + left.first_ref;
      Box box = Box::empty();
      for (int k = 0; k < n; ++k) box.grow(first[k].box);
      int axis = 0;
      for (int k = 1; k < 3; ++k)
        if (box.upper[k] - box.lower[k] > box.upper[axis] - box.lower[axis]) axis = k;
      const auto key = [axis](const PrimitiveRef& ref) { return ref.box.lower[axis] + ref.box.upper[axis]; };
      for (int k = 1; k < n; ++k)
        for (int j = k; j > 0 && key(first[j]) < key(first[j - 1]); --j) std::swap(first[j], first[j - 1]);
      std::array<Box, 2 * bvh_packet_width> prefix, suffix;  // boxes of the first / last k + 1 references
      for (int k = 0; k < n; ++k) {
        prefix[k] = k == 0 ? Box::empty() : prefix[k - 1];
        prefix[k].grow(first[k].box);
        suffix[k] = k == 0 ? Box::empty() : suffix[k - 1];
        suffix[k].grow(first[n - 1 - k].box);
      }
      int cut = n / 2;  // references on the left (kept only if every sum were NaN)
      float best_area = build_infinity;
      for (int k = n - bvh_packet_width; k <= bvh_packet_width; ++k) {
        const float area = prefix[k - 1].half_area() + suffix[n - k - 1].half_area();
        if (area < best_area) best_area = area, cut = k;
      }
      left.ref_count = cut;
      right.first_ref = left.first_ref + cut;
      right.ref_count = n - cut;
      set_child_box(nodes[static_cast<std::size_t>(left.node)], static_cast<std::size_t>(left.slot), prefix[cut - 1]);
      set_child_box(nodes[static_cast<std::size_t>(right.node)], static_cast<std::size_t>(right.slot),
                    suffix[n - cut - 1]);
    }
  });
}

// Writes one primitive into a packet lane (a float packet only gets triangles of float
// values, which the build checked, and spheres, whose doubles it keeps as bits).
template <typename Packet>
void set_lane(Packet& packet, int lane, const BvhPrimitive& p) {
  using Corner = std::remove_cvref_t<decltype(packet.a[0][0])>;
  if constexpr (std::is_same_v<Packet, BvhFloatPacket>) {
    if (p.triangle == sphere_marker) {
      put_sphere(packet, lane, p);
      packet.object[lane] = p.object;
      packet.triangle[lane] = p.triangle;
      return;
    }
  }
  for (int axis = 0; axis < 3; ++axis) {
    packet.a[axis][lane] = static_cast<Corner>(p.a[axis]);
    packet.b[axis][lane] = static_cast<Corner>(p.b[axis]);
    packet.c[axis][lane] = static_cast<Corner>(p.c[axis]);
  }
  packet.object[lane] = p.object;
  packet.triangle[lane] = p.triangle;
}
template void set_lane(BvhPacket&, int, const BvhPrimitive&);
template void set_lane(BvhFloatPacket&, int, const BvhPrimitive&);

}  // namespace raycast::detail
