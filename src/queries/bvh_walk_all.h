#pragma once
// The all-hits walk of the scene BVH (private to the library): every leaf whose
// float box the ray may meet within [t_min, t_max], in no particular order, for the
// queries that want every crossing (count, list, contains) or any hit (occluded).
//
// It is the float walk of bvh_traverse.cpp with a fixed threshold (t_max) in place
// of the best hit so far, and the same conservative box test: boxes padded by
// 2^-18 extent and rounded outward, origins bracketed by floats, the ray scaled to
// box space, every t comparison with slack (bvh_traverse.cpp gives the error budget).
// The crossing test errs as the watertight test does (its sheared corners are the
// same rounded values, and its t the same formula), so the budget covers it too.
// Rays the float walk cannot vouch for (the same conditions) get every packet.

#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "bvh/bvh_leaf.h"
#include "bvh/bvh_traverse_kernel.h"
#include "raycast/bvh.h"

namespace raycast::detail {

namespace {

// Whether the float walk is sound for this ray: the first-hit walk's own origin and
// direction conditions. On success, exponent is the ray's box-space exponent.
inline bool walk_is_sound(const SceneBvh& bvh, const Ray& ray, double t_min, int& exponent) {
  const double largest = ray.direction.cwiseAbs().maxCoeff();
  if (!origin_is_sound(bvh, ray.origin) || !direction_is_sound(ray, t_min, largest)) return false;
  exponent = box_exponent(largest);
  return true;
}

// The live children of a node: those whose slab interval meets [min threshold, max
// threshold] with the traversal's slack (bvh_traverse_generic.cpp's test). Written
// as plain loops over the eight slots so that the compiler can vectorise them.
inline unsigned live_children(const BvhNode& node, const BoxRay& r, float max_threshold) {
  const float* base = node.lower_x;
  float entry[bvh_width], exit[bvh_width];
  for (int slot = 0; slot < bvh_width; ++slot) entry[slot] = r.min_threshold, exit[slot] = max_threshold;
  for (int axis = 0; axis < 3; ++axis) {
    const float* near_bound = base + r.near_offset[axis];
    const float* far_bound = base + r.far_offset[axis];
    for (int slot = 0; slot < bvh_width; ++slot) {
      entry[slot] = std::max(entry[slot], (near_bound[slot] - r.origin_near[axis]) * r.inverse[axis]);
      exit[slot] = std::min(exit[slot], (far_bound[slot] - r.origin_far[axis]) * r.inverse[axis]);
    }
  }
  unsigned mask = 0;
  for (int slot = 0; slot < bvh_width; ++slot) mask |= static_cast<unsigned>(entry[slot] <= exit[slot] * alive_factor) << slot;
  return mask;
}

// walk_all on the tree's packets, of type Packet.
template <typename Packet, typename Visit>
inline bool walk_all_with(const SceneBvh& bvh, const Packet* packets, const Ray& ray, double t_min, double t_max,
                          const Visit& visit) {
  if (bvh.nodes.empty() || !(t_min <= t_max)) return false;
  int exponent = 0;
  if (!walk_is_sound(bvh, ray, t_min, exponent)) return visit(packets, static_cast<std::uint32_t>(packet_count(bvh)));
  BoxRay box_ray;
  float below[3], above[3];
  make_origin_brackets(ray.origin, below, above);
  make_box_ray(ray, below, above, t_min, exponent, box_ray);
  // t_max in box space, rounded up with the slack, as offer() rounds a best hit.
  const float max_threshold = round_up_to_float(t_max * (power_of_two(exponent) * (1 + 2 * traversal_slack)));

  TraversalStack<std::int32_t, 192> stack_room(bvh);
  std::int32_t* stack = stack_room.data();
  int size = 0;
  std::int32_t node = 0;
  while (true) {
    const BvhNode& current = bvh.nodes[node];
    unsigned mask = live_children(current, box_ray, max_threshold);
    // Every live child is asked for at once, before any is read: the walk waits on
    // memory (nodes and packets not in cache), not on the tests, and this overlaps the waits.
    for (unsigned live = mask; live != 0; live &= live - 1) {
      const int slot = __builtin_ctz(live);
      prefetch_child(bvh.nodes.data(), packets, current.child[slot], current.count[slot]);
    }
    while (mask != 0) {
      const int slot = __builtin_ctz(mask);
      mask &= mask - 1;
      const std::uint32_t count = current.count[slot] & ~leaf_has_spheres;
      if (count == 0) {
        stack[size++] = current.child[slot];
      } else if (visit(packets + current.child[slot], count)) {
        return true;
      }
    }
    if (size == 0) return false;
    node = stack[--size];
  }
}

// Calls visit(first, count) for the packets of every leaf the ray may meet within
// [t_min, t_max] (all packets when the float walk is not sound for it); stops as
// soon as visit returns true. Returns whether it was stopped. (visit takes either
// packet type: with_packets.)
template <typename Visit>
inline bool walk_all(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, const Visit& visit) {
  return with_packets(bvh, [&](const auto* packets) { return walk_all_with(bvh, packets, ray, t_min, t_max, visit); });
}

// The most walks walk_all_interleaved has in flight at once.
inline constexpr int interleaved_all_hit_walks = 12;

// walk_all for count rays at once: visit(r, first, count) gets the packets of every
// leaf ray r may meet within [t_min[r], t_max[r]], the same leaves as walk_all gives
// it (in another order), until it returns true for that ray. Up to
// interleaved_all_hit_walks walks are in flight; each hands its turn on when it moves
// to a node or a leaf (both asked for, prefetched, when found), so that the waits of
// several rays for memory overlap, and a finished walk's slot takes the next ray.
// For trees too big for the caches, where walks wait on memory.
template <typename Packet, typename Visit>
inline void walk_all_interleaved_with(const SceneBvh& bvh, const Packet* packets, int count, const Ray* rays,
                                      const double* t_min, const double* t_max, const Visit& visit) {
  if (bvh.nodes.empty()) return;
  struct Entry {
    std::int32_t child;
    std::uint32_t count;  // > 0: a leaf of this many packets (sphere flag cleared)
  };
  struct Walk {
    Entry* stack;
    int size;
    Entry next;  // the node or leaf to open at the walk's next turn
    int ray;
    BoxRay box_ray;
    float max_threshold;
  };
  const std::size_t capacity = static_cast<std::size_t>(bvh.max_depth) * bvh_width + 1;
  thread_local std::vector<Entry> stack_storage;
  if (stack_storage.size() < capacity * interleaved_all_hit_walks)
    stack_storage.resize(capacity * interleaved_all_hit_walks);
  const BvhNode* nodes = bvh.nodes.data();
  // Starts ray r's walk in w; false when the ray needs no walk (an empty range) or
  // gets every packet at once (the float walk cannot vouch for it), as in walk_all.
  const auto start = [&](Walk& w, int r) {
    if (!(t_min[r] <= t_max[r])) return false;
    int exponent = 0;
    if (!walk_is_sound(bvh, rays[r], t_min[r], exponent)) {
      (void)visit(r, packets, static_cast<std::uint32_t>(packet_count(bvh)));
      return false;
    }
    float below[3], above[3];
    make_origin_brackets(rays[r].origin, below, above);
    make_box_ray(rays[r], below, above, t_min[r], exponent, w.box_ray);
    w.max_threshold = round_up_to_float(t_max[r] * (power_of_two(exponent) * (1 + 2 * traversal_slack)));
    w.size = 0;
    w.next = {0, 0};
    w.ray = r;
    return true;
  };
  Walk walks[interleaved_all_hit_walks];
  int live_count = 0, next_ray = 0;
  const auto fill = [&](int slot) {
    while (next_ray < count)
      if (start(walks[slot], next_ray++)) return true;
    return false;
  };
  for (int slot = 0; slot < interleaved_all_hit_walks; ++slot) {
    walks[live_count].stack = stack_storage.data() + capacity * static_cast<std::size_t>(live_count);
    if (!fill(live_count)) break;
    ++live_count;
  }
  while (live_count > 0) {
    for (int k = 0; k < live_count;) {
      Walk& w = walks[k];
      if (w.next.count != 0) {
        if (visit(w.ray, packets + w.next.child, w.next.count)) w.size = 0;  // this ray is done
      } else {
        const BvhNode& current = nodes[w.next.child];
        for (unsigned live = live_children(current, w.box_ray, w.max_threshold); live != 0; live &= live - 1) {
          const int slot = __builtin_ctz(live);
          prefetch_child(nodes, packets, current.child[slot], current.count[slot]);
          w.stack[w.size++] = {current.child[slot], current.count[slot] & ~leaf_has_spheres};
        }
      }
      if (w.size > 0) {
        w.next = w.stack[--w.size];
        ++k;
      } else if (fill(k)) {
        ++k;  // finished: its slot took the next ray (the root is cached)
      } else {
        std::swap(w, walks[--live_count]);  // finished, none left: its place goes to the last walk
      }
    }
  }
}

template <typename Visit>
inline void walk_all_interleaved(const SceneBvh& bvh, int count, const Ray* rays, const double* t_min,
                                 const double* t_max, const Visit& visit) {
  with_packets(bvh, [&](const auto* packets) { walk_all_interleaved_with(bvh, packets, count, rays, t_min, t_max, visit); });
}

}  // namespace

}  // namespace raycast::detail
