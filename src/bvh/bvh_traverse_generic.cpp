// The BVH walk with scalar box tests: the portable kernel, same answers as AVX2.

#include <algorithm>

#include "bvh_traverse_kernel.h"

namespace raycast::detail {

namespace {

// The slab test of the 8 children of a node, one child at a time.
struct ScalarBoxTest {
  const BoxRay& r;

  unsigned operator()(const BvhNode& node, float best_threshold, float* entries) const {
    const float* base = node.lower_x;
    unsigned mask = 0;
    for (int slot = 0; slot < bvh_width; ++slot) {
      float entry = r.min_threshold, exit = best_threshold;
      for (int axis = 0; axis < 3; ++axis) {
        entry = std::max(entry, (base[r.near_offset[axis] + slot] - r.origin_near[axis]) * r.inverse[axis]);
        exit = std::min(exit, (base[r.far_offset[axis] + slot] - r.origin_far[axis]) * r.inverse[axis]);
      }
      entries[slot] = entry;
      if (entry <= exit * alive_factor) mask |= 1u << slot;
    }
    return mask;
  }
};

}  // namespace

void traverse_generic(const SceneBvh& bvh, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                      Search& search, const BoxRay& box_ray) {
  with_packets(bvh, [&](const auto* packets) {
    traverse_with(bvh, packets, search, ScalarBoxTest{box_ray}, [&](const auto* first, std::uint32_t count) {
      test_packets(first, count & ~leaf_has_spheres, ray, triangle_ray, min_t, search);
    });
  });
}

}  // namespace raycast::detail
