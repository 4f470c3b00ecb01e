// The wide tree of the build: the binary tree collapsed into 8-wide nodes, and
// the packets its leaves point to.

#include <algorithm>
#include <array>
#include <type_traits>
#include <vector>

#include "bvh_build_parts.h"
#include "bvh_leaf.h"

namespace raycast::detail {

// Collapses the binary tree into 8-wide nodes: each wide node takes its binary
// node's children and keeps opening the largest inner one until it has 8.
// Leaves get consecutive packet ranges, filled later.
BvhNodes collapse(const BuildNode* binary, int& max_depth, std::vector<LeafRecord>& leaves) {
  BvhNodes wide;
  max_depth = 0;
  struct Pending {
    int binary, wide, depth;
  };
  std::vector<Pending> stack;
  wide.emplace_back();
  stack.push_back({0, 0, 1});
  std::int32_t packets = 0;
  while (!stack.empty()) {
    const Pending pending = stack.back();
    stack.pop_back();
    max_depth = std::max(max_depth, pending.depth);

    std::array<int, bvh_width> children;  // (a fixed array: one wide node per pass, no allocation)
    std::size_t child_count = 0;
    if (binary[pending.binary].count > 0) {
      children[child_count++] = pending.binary;  // a root that is a leaf
    } else {
      children[child_count++] = binary[pending.binary].left;
      children[child_count++] = binary[pending.binary].right;
      while (child_count < bvh_width) {
        int widest = -1;
        float widest_area = -1;
        for (std::size_t k = 0; k < child_count; ++k) {
          const BuildNode& child = binary[children[k]];
          if (child.count == 0 && child.box.half_area() > widest_area)
            widest = static_cast<int>(k), widest_area = child.box.half_area();
        }
        if (widest < 0) break;
        const BuildNode& opened = binary[children[widest]];
        children[widest] = opened.left;
        children[child_count++] = opened.right;
      }
    }

    BvhNode node;
    for (int slot = 0; slot < bvh_width; ++slot) {
      node.lower_x[slot] = node.lower_y[slot] = node.lower_z[slot] = build_infinity;
      node.upper_x[slot] = node.upper_y[slot] = node.upper_z[slot] = -build_infinity;
      node.child[slot] = 0;
      node.count[slot] = 0;
    }
    for (std::size_t slot = 0; slot < child_count; ++slot) {
      const BuildNode& child = binary[children[slot]];
      node.lower_x[slot] = child.box.lower[0], node.upper_x[slot] = child.box.upper[0];
      node.lower_y[slot] = child.box.lower[1], node.upper_y[slot] = child.box.upper[1];
      node.lower_z[slot] = child.box.lower[2], node.upper_z[slot] = child.box.upper[2];
      if (child.count > 0) {
        const auto packet_count = static_cast<std::int32_t>(packet_cost(child.count));
        node.child[slot] = packets;
        node.count[slot] = static_cast<std::uint32_t>(packet_count);
        leaves.push_back({child.first, child.count, packets, pending.wide, static_cast<std::int32_t>(slot)});
        packets += packet_count;
      } else {
        node.child[slot] = static_cast<std::int32_t>(wide.size());
        wide.emplace_back();
        stack.push_back({children[slot], node.child[slot], pending.depth + 1});
      }
    }
    wide[pending.wide] = node;
  }
  wide.shrink_to_fit();
  return wide;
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
