// The BVH walk with AVX2 box tests: one 8-wide slab test per node (its parts are in
// bvh_bundle_walk.h). This file alone is compiled with -mavx2; bvh_traverse.cpp calls
// it only on CPUs that have AVX2.

#include <immintrin.h>

#include <optional>
#include <vector>

#include "bvh_bundle_walk.h"

namespace raycast::detail {

void traverse_avx2(const SceneBvh& bvh, const Ray& ray, const TriangleRay& triangle_ray, double min_t,
                   Search& search, const BoxRay& box_ray) {
  traverse_with(bvh, search, Avx2BoxTest(box_ray), Avx2LeafTest(ray, triangle_ray, min_t, search));
}

void traverse_interleaved_avx2(const SceneBvh& bvh, int count, const Ray* rays, const TriangleRay* triangle_rays,
                               const double* min_t, Search* searches, const BoxRay* box_rays) {
  // Each ray's walk is traverse_with's, cut where it moves to an inner node: the node is
  // asked for (prefetched) and the next ray takes its turn, so that the waits of several
  // rays for memory overlap. Each ray visits the same nodes in the same order as alone.
  const std::size_t capacity = static_cast<std::size_t>(bvh.max_depth) * (bvh_width - 1) + 1;
  thread_local std::vector<StackEntry> stack_storage;
  if (stack_storage.size() < capacity * interleaved_rays) stack_storage.resize(capacity * interleaved_rays);
  struct Walk {
    StackEntry* stack;
    int size;
    std::int32_t node;  // the inner node to open next
  };
  Walk walks[interleaved_rays];
  int live[interleaved_rays];
  int live_count = 0;
  const BvhNode* nodes = bvh.nodes.data();
  const BvhPacket* packets = bvh.packets.data();
  for (int r = 0; r < count; ++r) {
    walks[r] = {stack_storage.data() + capacity * static_cast<std::size_t>(r), 0, 0};
    live[live_count++] = r;
  }
  prefetch_child(nodes, packets, 0, 0);
  while (live_count > 0) {
    for (int k = 0; k < live_count;) {
      const int r = live[k];
      Walk& w = walks[r];
      Search& search = searches[r];
      const Avx2LeafTest leaf_test(rays[r], triangle_rays[r], min_t[r], search);
      // Open the node: push the live children sorted by entry, nearest on top.
      alignas(32) float entries[bvh_width];
      const BvhNode& current = nodes[w.node];
      const unsigned mask = Avx2BoxTest(box_rays[r])(current, search.best_threshold, entries);
      push_live_children(current, mask, entries, w.stack, w.size, nodes, packets);
      // Take the nearest waiting child still alive; leaves are tested at once.
      bool moved = false;
      while (w.size > 0) {
        const StackEntry next = w.stack[--w.size];
        if (next.entry > search.best_threshold * alive_factor) continue;
        if (next.count != 0) {
          leaf_test(packets + next.child, next.count);
          continue;
        }
        w.node = next.child;
        moved = true;
        break;
      }
      if (moved) {
        ++k;
      } else {
        live[k] = live[--live_count];  // finished: its place goes to the last live ray
      }
    }
  }
}


bool prepare_four_rays_avx2(const SceneBvh& bvh, const Ray* rays, const double* min_t, TriangleRay* triangle_rays,
                            Search* searches, BoxRay* box_rays) {
  if (bvh.nodes.empty() || !bvh.loose.empty()) return false;
  for (int r = 0; r < lanes; ++r)
    if (!(min_t[r] >= 0) || !(min_t[r] <= 0x1p1000) || !origin_is_sound(bvh, rays[r].origin)) return false;
  FourBoxRays box;
  if (!prepare_four_rays_with(bvh, rays, _mm256_loadu_pd(min_t), OwnPlaneNumerators(bvh, rays), triangle_rays, searches, box))
    return false;
  make_four_box_rays(box, min_t, [&](int r, float* below, float* above) {
    make_origin_brackets(rays[r].origin, below, above);
  }, box_rays);
  return true;
}

void nearest_planes_avx2(const SceneBvh& bvh, const Ray* rays, const double* min_t, std::optional<PreliminaryHit>* hits) {
  const __m256d dx = directions_along(rays, 0);
  const __m256d dy = directions_along(rays, 1);
  const __m256d dz = directions_along(rays, 2);
  __m256d best_t, best_object;
  nearest_plane_hits(bvh, dx, dy, dz, _mm256_loadu_pd(min_t), OwnPlaneNumerators(bvh, rays), best_t, best_object);
  alignas(32) double t[lanes], object[lanes];
  _mm256_store_pd(t, best_t);
  _mm256_store_pd(object, best_object);
  for (int r = 0; r < lanes; ++r)
    hits[r] = object[r] >= 0 ? std::optional<PreliminaryHit>(PreliminaryHit{t[r], static_cast<int>(object[r]), -1})
                             : std::nullopt;
}

namespace {

// prepare_shared_origin_bundle_avx2 for four of its rays.
bool prepare_four(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, double min_t,
                  TriangleRay* triangle_rays, Search* searches, BoxRay* box_rays) {
  FourBoxRays box;
  if (!prepare_four_rays(bvh, origin, rays, min_t, triangle_rays, searches, box)) return false;
  const double min_ts[lanes] = {min_t, min_t, min_t, min_t};
  make_four_box_rays(box, min_ts, [&](int, float* below, float* above) {
    std::copy_n(origin.below, 3, below);
    std::copy_n(origin.above, 3, above);
  }, box_rays);
  return true;
}

}  // namespace

bool prepare_shared_origin_bundle_avx2(const SceneBvh& bvh, const BvhOrigin& origin, int count, const Ray* rays,
                                       double min_t, TriangleRay* triangle_rays, Search* searches, BoxRay* box_rays) {
  if (!origin.sound || bvh.nodes.empty() || !bvh.loose.empty() || !(min_t >= 0) || !(min_t <= 0x1p1000))
    return false;
  for (int first = 0; first < count; first += lanes)
    if (!prepare_four(bvh, origin, rays + first, min_t, triangle_rays + first, searches + first, box_rays + first))
      return false;
  return true;
}

bool trace_large_shared_origin_bundle_avx2(const SceneBvh& bvh, const BvhOrigin& origin, const Ray* rays, double min_t,
                                           Search* searches, bool wide_leaves) {
  return trace_large_shared_origin_bundle(bvh, origin, rays, min_t, searches, wide_leaves);
}

void traverse_bundle_avx2(const SceneBvh& bvh, int count, const Ray* rays, const TriangleRay* triangle_rays,
                          double min_t, Search* searches, const BoxRay* box_rays) {
  if (count == large_bundle)
    traverse_bundle<large_bundle>(bvh, rays, triangle_rays, min_t, searches, box_rays,
                                  std::make_index_sequence<large_bundle>());
  else
    traverse_bundle<small_bundle>(bvh, rays, triangle_rays, min_t, searches, box_rays,
                                  std::make_index_sequence<small_bundle>());
}

}  // namespace raycast::detail
