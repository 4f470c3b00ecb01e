// The binary tree of the build: binned SAH (I. Wald, "On fast Construction of
// SAH-based Bounding Volume Hierarchies", 2007), built in parallel with oneTBB.

#include <immintrin.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstddef>
#include <memory>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_group.h>

#include "bvh_build_parts.h"

namespace raycast::detail {

namespace {

constexpr int bin_count = 32;
// Bins for a node of n primitives: 32 for big nodes, fewer for small ones, where
// setting up and sweeping 32 bins per axis costs more than binning the primitives
// (most of the build's splits are of small nodes).
constexpr int bins_for(int n) { return std::clamp(n / 2, 4, bin_count); }
constexpr int max_leaf_size = 8;
// Below this many primitives a subtree is built by one task, with its own stack.
constexpr int serial_threshold = 4096;
// Above this many primitives the binning itself runs in parallel.
constexpr int parallel_binning_threshold = 65536;
// SAH costs relative to one exact 4-wide packet test.
constexpr float traversal_cost = 2.0f;

// A box as two SSE registers (the fourth lane is unused): the binning loop grows
// three bins per primitive, and one min and one max per bin beat six scalar ones.
struct WideBox {
  __m128 lower, upper;  // left unset, so that unused bins cost nothing: start from empty()

  static WideBox empty() { return {_mm_set1_ps(build_infinity), _mm_set1_ps(-build_infinity)}; }

  void grow(__m128 other_lower, __m128 other_upper) {
    lower = _mm_min_ps(lower, other_lower);
    upper = _mm_max_ps(upper, other_upper);
  }
  void grow(const WideBox& other) { grow(other.lower, other.upper); }
  Box box() const {
    alignas(16) float low[4], high[4];
    _mm_store_ps(low, lower), _mm_store_ps(high, upper);
    Box b;
    for (int k = 0; k < 3; ++k) b.lower[k] = low[k], b.upper[k] = high[k];
    return b;
  }
};

// A reference's box corners as registers (PrimitiveRef is lower[3], upper[3], then
// two ints: the loads read one int past each corner, in the fourth lane).
static_assert(sizeof(PrimitiveRef) == 32 && offsetof(PrimitiveRef, box) == 0);
inline __m128 ref_lower(const PrimitiveRef& ref) { return _mm_loadu_ps(ref.box.lower.data()); }
inline __m128 ref_upper(const PrimitiveRef& ref) { return _mm_loadu_ps(ref.box.upper.data()); }

// Per-bin statistics of a binning pass over one axis set.
// Only the first `used` bins of each axis are set up and read.
struct Bins {
  int used;
  std::array<std::array<WideBox, bin_count>, 3> boxes;
  std::array<std::array<int, bin_count>, 3> counts;

  explicit Bins(int used_bins) : used(used_bins) {
    for (int axis = 0; axis < 3; ++axis)
      for (int b = 0; b < used; ++b) boxes[axis][b] = WideBox::empty(), counts[axis][b] = 0;
  }

  void merge(const Bins& other) {
    for (int axis = 0; axis < 3; ++axis)
      for (int b = 0; b < used; ++b) {
        boxes[axis][b].grow(other.boxes[axis][b]);
        counts[axis][b] += other.counts[axis][b];
      }
  }
};

// Maps a reference's centroid to its bins along the three axes.
struct BinMapping {
  std::array<float, 3> origin, scale;
  int bins;  // per axis
  // The bins of a reference along all three axes at once (SSE2), clamped in float
  // before truncation. The binning and the partition both use this, so they agree.
  void bins_of(const PrimitiveRef& ref, int out[4]) const {
    const __m128 centroid = _mm_mul_ps(_mm_set1_ps(0.5f), _mm_add_ps(ref_lower(ref), ref_upper(ref)));
    __m128 scaled = _mm_mul_ps(_mm_sub_ps(centroid, _mm_setr_ps(origin[0], origin[1], origin[2], 0)),
                               _mm_setr_ps(scale[0], scale[1], scale[2], 0));
    // max(x, 0) gives 0 for NaN too; bins - 1 truncates to the last bin.
    scaled = _mm_min_ps(_mm_max_ps(scaled, _mm_setzero_ps()), _mm_set1_ps(static_cast<float>(bins - 1)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm_cvttps_epi32(scaled));
  }
};

// The builder of the binary tree: nodes are claimed from a shared counter, and
// large subtrees are handed to tasks, so neither recursion nor waiting nests.
class BinaryBuilder {
 public:
  // Room for the largest possible tree (2n - 1 nodes), allocated but not touched:
  // only the pages of nodes actually made become resident.
  explicit BinaryBuilder(PrimitiveRefs& refs)
      : refs_(refs),
        nodes_(std::allocator<BuildNode>().allocate(2 * refs.size()), BuildNodesDeleter{2 * refs.size()}) {}

  // Builds the tree under a root of this box (its references' centroids in
  // centroids) and hands over its nodes.
  BuildNodes build(const Box& box, const Box& centroids) {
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
        const PrimitiveRef& ref = refs_[k];
        const __m128 lower = ref_lower(ref), upper = ref_upper(ref);
        int b[4];
        mapping.bins_of(ref, b);
        for (int axis = 0; axis < 3; ++axis) {
          bins.boxes[axis][b[axis]].grow(lower, upper);
          ++bins.counts[axis][b[axis]];
        }
      }
    };
    if (end - begin < parallel_binning_threshold) {
      Bins bins(mapping.bins);
      bin_block(begin, end, bins);
      return bins;
    }
    return tbb::parallel_reduce(
        tbb::blocked_range<int>(begin, end, 8192), Bins(mapping.bins),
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
    // A node that may be a leaf is one, before any binning: as a leaf it costs at most
    // packet_cost(max_leaf_size) packet tests, and a split costs traversal_cost plus its
    // children's share, never less, so the SAH would choose the leaf whatever the bins.
    static_assert(packet_cost(max_leaf_size) <= traversal_cost);
    if (count <= max_leaf_size) return make_leaf();

    // Find the cheapest binned split over the axes where the centroids spread.
    BinMapping mapping;
    mapping.bins = bins_for(count);
    bool any_axis = false;
    for (int axis = 0; axis < 3; ++axis) {
      const float extent = work.centroids.upper[axis] - work.centroids.lower[axis];
      mapping.origin[axis] = work.centroids.lower[axis];
      mapping.scale[axis] = extent > 0 ? static_cast<float>(mapping.bins) * (1 - 1e-6f) / extent : 0;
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
        WideBox right = WideBox::empty();
        int right_count = 0;
        for (int b = mapping.bins - 1; b > 0; --b) {
          right.grow(bins.boxes[axis][b]);
          right_count += bins.counts[axis][b];
          right_cost[b] = right.box().half_area() * packet_cost(right_count);
        }
        WideBox left = WideBox::empty();
        int left_count = 0;
        for (int b = 1; b < mapping.bins; ++b) {
          left.grow(bins.boxes[axis][b - 1]);
          left_count += bins.counts[axis][b - 1];
          if (left_count == 0 || left_count == count) continue;
          const float cost = left.box().half_area() * packet_cost(left_count) + right_cost[b];
          if (cost < best_cost) best_cost = cost, best_axis = axis, best_bin = b;
        }
      }
    }

    // (A node of more than max_leaf_size primitives is always split: by the best bin, or
    // in halves when the centroids do not spread.)

    // Partition the references and grow the two sides' boxes and centroid boxes in
    // the same pass (the children need them, and a second pass costs as much again).
    WideBox sides[2] = {WideBox::empty(), WideBox::empty()};
    WideBox centroid_sides[2] = {WideBox::empty(), WideBox::empty()};
    const auto take = [&](const PrimitiveRef& ref, int side) {
      const __m128 lower = ref_lower(ref), upper = ref_upper(ref);
      sides[side].grow(lower, upper);
      const __m128 centroid = _mm_mul_ps(_mm_set1_ps(0.5f), _mm_add_ps(lower, upper));
      centroid_sides[side].grow(centroid, centroid);
    };
    int middle;
    if (best_axis >= 0) {
      const auto goes_left = [&](const PrimitiveRef& ref) {
        int b[4];
        mapping.bins_of(ref, b);
        return b[best_axis] < best_bin;
      };
      int i = work.begin, j = work.end - 1;
      while (true) {
        while (i <= j && goes_left(refs_[i])) take(refs_[i++], 0);
        while (i <= j && !goes_left(refs_[j])) take(refs_[j--], 1);
        if (i > j) break;
        std::swap(refs_[i], refs_[j]);  // now both are on their sides
        take(refs_[i++], 0);
        take(refs_[j--], 1);
      }
      middle = i;
    } else {
      // Every centroid is the same point (duplicates): halve by index, which
      // keeps the tree balanced however many copies there are.
      middle = work.begin + count / 2;
      for (int k = work.begin; k < work.end; ++k) take(refs_[k], k < middle ? 0 : 1);
    }

    const int left_node = next_node_.fetch_add(2);
    node.left = left_node;
    node.right = left_node + 1;
    const int ranges[2][2] = {{work.begin, middle}, {middle, work.end}};
    for (int side = 0; side < 2; ++side) {
      std::construct_at(nodes_.get() + left_node + side)->box = sides[side].box();
      children[side] = {left_node + side, ranges[side][0], ranges[side][1], centroid_sides[side].box()};
    }
    return true;
  }

  PrimitiveRefs& refs_;
  BuildNodes nodes_;
  std::atomic<int> next_node_{0};
  tbb::task_group tasks_;
};

}  // namespace

BuildNodes build_binary_tree(PrimitiveRefs& refs, const Box& box, const Box& centroids) {
  BinaryBuilder builder(refs);
  return builder.build(box, centroids);
}

}  // namespace raycast::detail
