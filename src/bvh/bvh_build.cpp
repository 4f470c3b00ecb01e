// Building the scene BVH: primitive references (bvh_refs.cpp), a parallel
// binned-SAH binary tree (bvh_sah.cpp), collapsed into 8-wide nodes whose leaves
// hold packets of primitives in leaf order (bvh_collapse.cpp).

#include <algorithm>
#include <atomic>
#include <bit>
#include <cstdint>
#include <cmath>
#include <limits>
#ifdef __GLIBC__
#include <malloc.h>
#endif
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include "bvh_build_parts.h"
#include "bvh_leaf.h"
#include "bvh_traverse_kernel.h"

namespace raycast {

using namespace detail;

namespace {

// The largest tree (in primitives) whose collapse splits leaves into free slots.
constexpr std::size_t split_leaves_up_to = std::size_t{1} << 20;

bool all_finite_centre(const Sphere& sphere) {
  return std::isfinite(sphere.center[0]) && std::isfinite(sphere.center[1]) && std::isfinite(sphere.center[2]);
}

// When build_scene_bvh stores float corners (set_float_corners).
std::atomic<FloatCorners> float_corners_policy{FloatCorners::big_trees};

// Whether x is a float value (or not finite: such primitives are never in packets),
// from its bits: a multiple of the float spacing at its exponent, within float's range.
// (Not as double(float(x)) == x: GCC 12's SLP vectoriser folds that round trip away
// when it pairs two of them, and then every double would pass.)
bool is_float_value(double x) {
  const auto bits = std::bit_cast<std::uint64_t>(x);
  const int biased = static_cast<int>(bits >> 52 & 0x7ff);
  const std::uint64_t mantissa = bits & ((std::uint64_t{1} << 52) - 1);
  if (biased == 0x7ff) return true;       // an infinity or NaN
  if (biased == 0) return mantissa == 0;  // zero (double subnormals are far below float's least)
  const int exponent = biased - 1023;
  // The value's lowest set bit, 2^(exponent - 52 + zeros), must be no finer than float's
  // spacing there: 2^(exponent - 23) for normal floats, 2^-149 below them.
  const int lowest_bit = exponent - 52 + std::countr_zero(mantissa | std::uint64_t{1} << 52);
  return exponent <= 127 && lowest_bit >= std::max(exponent - 23, -149);
}

// Whether the tree's packets can hold their corners as floats: every triangle corner a
// float value, as in meshes read from STL, PLY or float32 arrays (spheres keep their
// doubles as bits: put_sphere). (Every mesh vertex is checked, used or not: one pass,
// no lookups.)
bool corners_are_floats(const Scene& scene) {
  for (const Object& object : scene.objects) {
    const auto floats = [](const Eigen::Vector3d& v) { return is_float_value(v[0]) && is_float_value(v[1]) && is_float_value(v[2]); };
    if (const auto* mesh = std::get_if<Mesh>(&object)) {
      if (!std::all_of(mesh->vertices.begin(), mesh->vertices.end(), floats)) return false;
    } else if (const auto* single = std::get_if<Triangle>(&object)) {
      if (!std::all_of(single->corners.begin(), single->corners.end(), floats)) return false;
    }
  }
  return true;
}

// Whether consecutive references (in leaf order) lie far apart in their meshes: a mean
// distance of more than 2^14 triangles over the first 4096 pairs of one object. (Measured
// on the benchmark's meshes: 66,093 for the soup, 107 to 1,331 for the others; there, the
// fill's prefetches took the soup's build from 92 to 75 ms and cost the height field 4%.)
template <typename Ids>
bool references_scattered(const Ids& ids) {
  double distance = 0;
  std::size_t pairs = 0;
  for (std::size_t k = 0; k + 1 < ids.size() && pairs < 4096; ++k)
    if (ids[k + 1].object == ids[k].object)
      distance += std::abs(static_cast<double>(ids[k + 1].triangle) - ids[k].triangle), ++pairs;
  return pairs > 0 && distance > 0x1p14 * static_cast<double>(pairs);
}

// Fills packets (of either corner type) leaf by leaf, in parallel, each triangle's
// corners in canonical order (done once here, not per ray); unused lanes keep three
// equal (zero) corners, which no ray can hit. The array is allocated unwritten and
// each leaf writes its own packets whole (the leaves' ranges tile them), so that
// first touching a big tree's packets is shared among the threads.
template <typename Packets, typename Ids>
void fill_packets(const Scene& scene, const std::vector<LeafRecord>& leaves, const Ids& ids, std::size_t packet_count,
                  Packets& packets, SceneBvh& bvh) {
  const bool scattered = references_scattered(ids);
  using Packet = typename Packets::value_type;
  packets.resize(packet_count);
  bvh.corner_orders.resize(packet_count * bvh_packet_width);
  Packet empty_packet{};
  for (int lane = 0; lane < bvh_packet_width; ++lane) empty_packet.object[lane] = -1, empty_packet.triangle[lane] = -1;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size(), 1024),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      // Where the leaves' triangles come from all over the mesh (a soup's),
                      // each leaf asks early for the corner indices of the leaf four ahead and
                      // the vertices of the one two ahead.
                      const auto prefetch = [&](std::size_t ahead, bool corners) {
                        if (!scattered || ahead >= range.end()) return;
                        const LeafRecord& later = leaves[ahead];
                        for (int k = 0; k < later.ref_count; ++k) {
                          const auto& id = ids[static_cast<std::size_t>(later.first_ref + k)];
                          prefetch_primitive(scene, id.object, id.triangle, corners);
                        }
                      };
                      for (std::size_t l = range.begin(); l != range.end(); ++l) {
                        prefetch(l + 4, false);
                        prefetch(l + 2, true);
                        const LeafRecord& leaf = leaves[l];
                        const auto first_packet = static_cast<std::size_t>(leaf.first_packet);
                        const auto leaf_packets = static_cast<std::size_t>(packet_cost(leaf.ref_count));
                        std::fill_n(packets.begin() + first_packet, leaf_packets, empty_packet);
                        std::fill_n(bvh.corner_orders.begin() + first_packet * bvh_packet_width,
                                    leaf_packets * bvh_packet_width, identity_corner_order);
                        bool spheres = false;
                        for (int k = 0; k < leaf.ref_count; ++k) {
                          const auto& id = ids[leaf.first_ref + k];
                          spheres = spheres || id.triangle == sphere_marker;
                          BvhPrimitive p = primitive_at(scene, id.object, id.triangle);
                          const std::size_t lane = first_packet * bvh_packet_width + static_cast<std::size_t>(k);
                          bvh.corner_orders[lane] = put_in_canonical_order(p);
                          set_lane(packets[lane / bvh_packet_width], static_cast<int>(lane % bvh_packet_width), p);
                        }
                        if (spheres) bvh.nodes[leaf.node].count[leaf.slot] |= leaf_has_spheres;
                      }
                    });
}

}  // namespace

SceneBvh build_scene_bvh(const Scene& scene) {
  SceneBvh bvh;
  PrimitiveRefs refs = make_refs(scene, bvh);
  bvh.primitive_count = refs.size();
  // Loose primitives take the same leaf test, which reads canonical corners; their
  // normals come from the scene.
  for (BvhPrimitive& p : bvh.loose) put_in_canonical_order(p);

  // The scene's extent sets the box padding that absorbs the exact tests'
  // rounding (see bvh_traverse.cpp for the error budget).
  const double extent = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, refs.size(), 16384), 0.0,
      [&](const tbb::blocked_range<std::size_t>& range, double largest) {
        for (std::size_t k = range.begin(); k != range.end(); ++k)
          for (int axis = 0; axis < 3; ++axis)
            largest = std::max({largest, std::abs(static_cast<double>(refs[k].box.lower[axis])),
                                std::abs(static_cast<double>(refs[k].box.upper[axis]))});
        return largest;
      },
      [](double x, double y) { return std::max(x, y); });
  double min_radius = std::numeric_limits<double>::infinity();
  for (const Object& object : scene.objects)
    if (const auto* sphere = std::get_if<Sphere>(&object))
      if (std::isfinite(sphere->radius) && all_finite_centre(*sphere)) min_radius = std::min(min_radius, sphere->radius);
  bvh.extent = extent;
  bvh.min_sphere_radius = std::isfinite(min_radius) ? min_radius : 0;
  if (refs.empty()) return bvh;
  // Pad every box; the same pass gathers the root's box and its centroids' box
  // (minima and maxima: the same whatever the threads' order).
  const double pad = std::ldexp(extent, -18);
  struct RootBoxes {
    Box box = Box::empty(), centroids = Box::empty();
  };
  const RootBoxes root = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, refs.size(), 16384), RootBoxes{},
      [&](const tbb::blocked_range<std::size_t>& range, RootBoxes boxes) {
        for (std::size_t k = range.begin(); k != range.end(); ++k) {
          Box& box = refs[k].box;
          for (int axis = 0; axis < 3; ++axis) {
            box.lower[axis] = round_down(static_cast<double>(box.lower[axis]) - pad);
            box.upper[axis] = round_up(static_cast<double>(box.upper[axis]) + pad);
          }
          boxes.box.grow(box);
          boxes.centroids.grow(refs[k].centroid());
        }
        return boxes;
      },
      [](RootBoxes left, const RootBoxes& right) {
        left.box.grow(right.box);
        left.centroids.grow(right.centroids);
        return left;
      });

  std::vector<LeafRecord> leaves;
  {
    const BuildNodes binary = build_binary_tree(refs, root.box, root.centroids);
    int max_depth = 0;
    // Leaves split into free slots make renders of trees up to about a million
    // primitives 2-6% faster; on the 5.2M mesh, whose walks wait for memory, the extra
    // leaves made the render 2% slower and the build 10% slower (README, The fast path).
    std::vector<LeafSplit> splits;
    bvh.nodes = collapse(binary.get(), refs.size() <= split_leaves_up_to, max_depth, leaves, splits);
    bvh.max_depth = max_depth;
    split_leaves(refs, bvh.nodes, leaves, splits);
  }

  // Keep only which primitive each reference is, so that the packets need not
  // share the peak of memory with the boxes.
  struct PrimitiveId {
    std::int32_t object, triangle;
  };
  std::vector<PrimitiveId> ids(refs.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, refs.size(), 16384),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t k = range.begin(); k != range.end(); ++k)
                        ids[k] = {refs[k].object, refs[k].triangle};
                    });
  PrimitiveRefs().swap(refs);  // (refs = {} would keep the capacity)
#ifdef __GLIBC__
  // Hand the freed build memory back to the system before the packets are
  // allocated, so the two never count together in the peak resident memory.
  malloc_trim(0);
#endif

  std::size_t packet_count = 0;
  for (const LeafRecord& leaf : leaves) packet_count += static_cast<std::size_t>(packet_cost(leaf.ref_count));
  const FloatCorners policy = float_corners_policy.load(std::memory_order_relaxed);
  const bool big = packet_count * sizeof(BvhPacket) > walk_cache_bytes;  // the double packets alone
  const bool wanted = policy == FloatCorners::whenever_exact || (policy == FloatCorners::big_trees && big);
  if (wanted && corners_are_floats(scene))
    fill_packets(scene, leaves, ids, packet_count, bvh.float_packets, bvh);
  else
    fill_packets(scene, leaves, ids, packet_count, bvh.packets, bvh);
  return bvh;
}

std::size_t bvh_memory_bytes(const SceneBvh& bvh) {
  return bvh.nodes.capacity() * sizeof(BvhNode) +
         bvh.packets.capacity() * sizeof(BvhPacket) + bvh.float_packets.capacity() * sizeof(BvhFloatPacket) +
         bvh.corner_orders.capacity() +
         bvh.planes.capacity() * sizeof(BvhPlane) + bvh.loose.capacity() * sizeof(BvhPrimitive);
}

void detail::set_float_corners(FloatCorners policy) { float_corners_policy = policy; }

}  // namespace raycast
