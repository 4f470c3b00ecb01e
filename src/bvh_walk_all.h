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

#include "bvh_leaf.h"
#include "bvh_traverse_kernel.h"
#include "raycast/bvh.h"

namespace raycast::detail {

namespace {

// Whether the float walk is sound for this ray: bvh_traverse.cpp's origin and
// direction conditions (finite data, origin not too far for the box pad and the
// sphere error, min_t and the direction's size within the exponent range).
// On success, exponent is the ray's box-space exponent.
inline bool walk_is_sound(const SceneBvh& bvh, const Ray& ray, double t_min, int& exponent) {
  const Eigen::Vector3d& o = ray.origin;
  const Eigen::Vector3d& d = ray.direction;
  if (!o.allFinite() || !d.allFinite()) return false;
  const double extent = bvh.extent;
  if (!(extent >= 0x1p-60 && extent <= 0x1p60)) return false;
  const double origin_size = o.cwiseAbs().maxCoeff();
  if (origin_size > 0x1p20 * extent) return false;
  if (bvh.min_sphere_radius > 0) {
    const double reach = origin_size + extent;
    if (3 * reach * reach > 0x1p32 * extent * bvh.min_sphere_radius) return false;
  }
  if (!(t_min >= 0) || !(t_min <= 0x1p1000)) return false;
  const double largest = d.cwiseAbs().maxCoeff();
  if (!(largest >= 0x1p-1000 && largest <= 0x1p1000)) return false;
  exponent = box_exponent(largest);
  return true;
}

// Floats strictly below and above each coordinate of a finite origin (the slab
// bounds that can only widen a slab, whichever way the ray goes).
inline void bracket_origin(const Eigen::Vector3d& origin, float* below, float* above) {
  for (int axis = 0; axis < 3; ++axis) {
    const double o = origin[axis];
    const float nearest = static_cast<float>(o);
    below[axis] = next_float_down(static_cast<double>(nearest) < o ? nearest : next_float_down(nearest));
    above[axis] = next_float_up(static_cast<double>(nearest) > o ? nearest : next_float_up(nearest));
  }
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

// Calls visit(first, count) for the packets of every leaf the ray may meet within
// [t_min, t_max] (all packets when the float walk is not sound for it); stops as
// soon as visit returns true. Returns whether it was stopped.
template <typename Visit>
inline bool walk_all(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, const Visit& visit) {
  if (bvh.nodes.empty() || !(t_min <= t_max)) return false;
  int exponent = 0;
  if (!walk_is_sound(bvh, ray, t_min, exponent))
    return visit(bvh.packets.data(), static_cast<std::uint32_t>(bvh.packets.size()));
  BoxRay box_ray;
  float below[3], above[3];
  bracket_origin(ray.origin, below, above);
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
      prefetch_child(bvh.nodes.data(), bvh.packets.data(), current.child[slot], current.count[slot]);
    }
    while (mask != 0) {
      const int slot = __builtin_ctz(mask);
      mask &= mask - 1;
      const std::uint32_t count = current.count[slot] & ~leaf_has_spheres;
      if (count == 0) {
        stack[size++] = current.child[slot];
      } else if (visit(bvh.packets.data() + current.child[slot], count)) {
        return true;
      }
    }
    if (size == 0) return false;
    node = stack[--size];
  }
}

}  // namespace

}  // namespace raycast::detail
