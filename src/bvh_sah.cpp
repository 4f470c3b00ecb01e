// The binary tree of the build: binned SAH (I. Wald, "On fast Construction of
// SAH-based Bounding Volume Hierarchies", 2007), built in parallel with oneTBB.

#include <algorithm>
#include <array>
#include <atomic>
#include <memory>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_group.h>

#include "bvh_build_parts.h"

namespace raycast::detail {

namespace {

constexpr int bin_count = 32;
constexpr int max_leaf_size = 8;
// Below this many primitives a subtree is built by one task, with its own stack.
constexpr int serial_threshold = 4096;
// Above this many primitives the binning itself runs in parallel.
constexpr int parallel_binning_threshold = 65536;
// SAH costs relative to one exact 4-wide packet test.
constexpr float traversal_cost = 2.0f;

// Per-bin statistics of a binning pass over one axis set.
struct Bins {
  std::array<std::array<Box, bin_count>, 3> boxes;
  std::array<std::array<int, bin_count>, 3> counts{};

  void merge(const Bins& other) {
    for (int axis = 0; axis < 3; ++axis)
      for (int b = 0; b < bin_count; ++b) {
        boxes[axis][b].grow(other.boxes[axis][b]);
        counts[axis][b] += other.counts[axis][b];
      }
  }
};

// Maps a centroid coordinate to its bin along one axis.
struct BinMapping {
  std::array<float, 3> origin, scale;
  int bin(const std::array<float, 3>& centroid, int axis) const {
    const int b = static_cast<int>((centroid[axis] - origin[axis]) * scale[axis]);
    return std::clamp(b, 0, bin_count - 1);
  }
};

// The builder of the binary tree: nodes are claimed from a shared counter, and
// large subtrees are handed to tasks, so neither recursion nor waiting nests.
class BinaryBuilder {
 public:
  // Room for the largest possible tree (2n - 1 nodes), allocated but not touched:
  // only the pages of nodes actually made become resident.
  explicit BinaryBuilder(std::vector<PrimitiveRef>& refs)
      : refs_(refs),
        nodes_(std::allocator<BuildNode>().allocate(2 * refs.size()), BuildNodesDeleter{2 * refs.size()}) {}

  // Builds the tree and hands over its nodes.
  BuildNodes build() {
    Box box, centroids;
    for (const PrimitiveRef& ref : refs_) box.grow(ref.box), centroids.grow(ref.centroid());
    std::construct_at(nodes_.get())->box = box;
    next_node_ = 1;
    tasks_.run([=, this] { build_subtree(0, 0, static_cast<int>(refs_.size()), centroids); });
    tasks_.wait();
    return std::move(nodes_);
  }

 private:
  struct Work {
    int node, begin, end;
    Box centroids;
  };

  // Builds the subtree of node over refs_[begin, end) with an explicit stack;
  // children too large for one task are handed to new tasks.
  void build_subtree(int node, int begin, int end, const Box& centroids) {
    std::vector<Work> stack{{node, begin, end, centroids}};
    while (!stack.empty()) {
      const Work work = stack.back();
      stack.pop_back();
      Work children[2];
      if (!split(work, children)) continue;
      for (const Work& child : children) {
        if (child.end - child.begin > serial_threshold)
          tasks_.run([=, this] { build_subtree(child.node, child.begin, child.end, child.centroids); });
        else
          stack.push_back(child);
      }
    }
  }

  Bins bin_range(int begin, int end, const BinMapping& mapping) const {
    auto bin_block = [&](int from, int to, Bins& bins) {
      for (int k = from; k < to; ++k) {
        const auto centroid = refs_[k].centroid();
        for (int axis = 0; axis < 3; ++axis) {
          const int b = mapping.bin(centroid, axis);
          bins.boxes[axis][b].grow(refs_[k].box);
          ++bins.counts[axis][b];
        }
      }
    };
    if (end - begin < parallel_binning_threshold) {
      Bins bins;
      bin_block(begin, end, bins);
      return bins;
    }
    return tbb::parallel_reduce(
        tbb::blocked_range<int>(begin, end, 8192), Bins{},
        [&](const tbb::blocked_range<int>& range, Bins bins) {
          bin_block(range.begin(), range.end(), bins);
          return bins;
        },
        [](Bins left, const Bins& right) {
          left.merge(right);
          return left;
        });
  }

  // Makes work.node a leaf or splits it; on a split fills the two children and returns true.
  bool split(const Work& work, Work children[2]) {
    BuildNode& node = nodes_[work.node];
    const int count = work.end - work.begin;
    auto make_leaf = [&] {
      node.first = work.begin;
      node.count = count;
      return false;
    };
    if (count == 1) return make_leaf();

    // Find the cheapest binned split over the axes where the centroids spread.
    BinMapping mapping;
    bool any_axis = false;
    for (int axis = 0; axis < 3; ++axis) {
      const float extent = work.centroids.upper[axis] - work.centroids.lower[axis];
      mapping.origin[axis] = work.centroids.lower[axis];
      mapping.scale[axis] = extent > 0 ? bin_count * (1 - 1e-6f) / extent : 0;
      any_axis = any_axis || extent > 0;
    }
    int best_axis = -1, best_bin = 0;
    float best_cost = build_infinity;
    if (any_axis) {
      const Bins bins = bin_range(work.begin, work.end, mapping);
      for (int axis = 0; axis < 3; ++axis) {
        if (mapping.scale[axis] == 0) continue;
        // Sweep from the right, then from the left: cost of splitting before bin b.
        std::array<float, bin_count> right_cost{};
        Box right;
        int right_count = 0;
        for (int b = bin_count - 1; b > 0; --b) {
          right.grow(bins.boxes[axis][b]);
          right_count += bins.counts[axis][b];
          right_cost[b] = right.half_area() * packet_cost(right_count);
        }
        Box left;
        int left_count = 0;
        for (int b = 1; b < bin_count; ++b) {
          left.grow(bins.boxes[axis][b - 1]);
          left_count += bins.counts[axis][b - 1];
          if (left_count == 0 || left_count == count) continue;
          const float cost = left.half_area() * packet_cost(left_count) + right_cost[b];
          if (cost < best_cost) best_cost = cost, best_axis = axis, best_bin = b;
        }
      }
    }

    const float area = node.box.half_area();
    const float leaf_cost = packet_cost(count);
    const float split_cost = area > 0 ? traversal_cost + best_cost / area : build_infinity;
    if (count <= max_leaf_size && (best_axis < 0 || leaf_cost <= split_cost)) return make_leaf();

    int middle;
    if (best_axis >= 0) {
      auto* first = refs_.data() + work.begin;
      auto* last = refs_.data() + work.end;
      middle = static_cast<int>(
          std::partition(first, last, [&](const PrimitiveRef& ref) { return mapping.bin(ref.centroid(), best_axis) < best_bin; }) -
          refs_.data());
    } else {
      // Every centroid is the same point (duplicates): halve by index, which
      // keeps the tree balanced however many copies there are.
      middle = work.begin + count / 2;
    }

    const int left_node = next_node_.fetch_add(2);
    node.left = left_node;
    node.right = left_node + 1;
    const int ranges[2][2] = {{work.begin, middle}, {middle, work.end}};
    for (int side = 0; side < 2; ++side) {
      Box box, centroids;
      for (int k = ranges[side][0]; k < ranges[side][1]; ++k)
        box.grow(refs_[k].box), centroids.grow(refs_[k].centroid());
      std::construct_at(nodes_.get() + left_node + side)->box = box;
      children[side] = {left_node + side, ranges[side][0], ranges[side][1], centroids};
    }
    return true;
  }

  std::vector<PrimitiveRef>& refs_;
  BuildNodes nodes_;
  std::atomic<int> next_node_{0};
  tbb::task_group tasks_;
};

}  // namespace

BuildNodes build_binary_tree(std::vector<PrimitiveRef>& refs) {
  BinaryBuilder builder(refs);
  return builder.build();
}

}  // namespace raycast::detail
