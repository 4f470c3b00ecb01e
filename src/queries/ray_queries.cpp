// The batch queries: rays in chunks of batch_grain, handed to oneTBB's threads.
// Each ray's result is written by the one task that traces it, and the lists are
// joined in ray order, so nothing depends on how many threads share the work.

#include "raycast/ray_queries.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <span>
#include <utility>
#include <vector>
#include <stdexcept>
#include <string>
#include <variant>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/partitioner.h>

#include <Eigen/Geometry>

#include "bvh/bvh_traverse_kernel.h"
#include "raycast/bvh.h"
#include "raycast/crossings.h"
#include "raycast/mesh_info.h"

namespace raycast {

namespace {

constexpr double infinity = std::numeric_limits<double>::infinity();

// Throws Cancelled when the flag is set.
void check(const CancelFlag* cancel) {
  if (cancel != nullptr && cancel->load(std::memory_order_relaxed)) throw Cancelled();
}

// Calls body(first, last) on chunks of at most batch_grain of the count items, in
// parallel, checking the cancel flag before each. oneTBB waits for the chunks under
// way and rethrows Cancelled in the calling thread; chunks not yet started never run.
template <typename Body>
void for_each_chunk(std::size_t count, const CancelFlag* cancel, const Body& body) {
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, count, batch_grain),
      [&](const tbb::blocked_range<std::size_t>& range) {
        check(cancel);
        body(range.begin(), range.end());
      },
      tbb::simple_partitioner());
}

// A group of rays with their ranges, for the batch count_crossings and occluded
// (which interleave their walks on big trees).
struct RayGroup {
  static constexpr std::size_t size = 256;
  Ray rays[size];
  double t_min[size], t_max[size];

  void set(std::size_t r, const Ray& ray, double low, double high) {
    rays[r] = ray;
    t_min[r] = low;
    t_max[r] = high;
  }
  // The first n rays' crossings (of only_object, or of all objects when negative) into counts.
  void count(const SceneBvh& bvh, std::size_t n, int only_object, std::int32_t* counts) const {
    count_crossings(bvh, std::span<const Ray>(rays, n), std::span<const double>(t_min, n),
                    std::span<const double>(t_max, n), only_object, counts);
  }
  // Whether each of the first n rays hits anything in its range, into hits.
  void occluded(const SceneBvh& bvh, std::size_t n, std::uint8_t* hits) const {
    raycast::occluded(bvh, std::span<const Ray>(rays, n), std::span<const double>(t_min, n),
                      std::span<const double>(t_max, n), hits);
  }
};

const char* kind_of(const Object& object) {
  if (std::holds_alternative<Sphere>(object)) return "a sphere";
  if (std::holds_alternative<Plane>(object)) return "a plane";
  if (std::holds_alternative<Triangle>(object)) return "a triangle";
  return "a mesh";
}

}  // namespace

void require_closed_mesh(const Scene& scene, int object) {
  const std::string name = "contains: object " + std::to_string(object);
  if (object < 0 || static_cast<std::size_t>(object) >= scene.objects.size())
    throw std::invalid_argument(name + ": no such object (the scene has " + std::to_string(scene.objects.size()) +
                                ")");
  const auto* mesh = std::get_if<Mesh>(&scene.objects[object]);
  if (mesh == nullptr) throw std::invalid_argument(name + ": is " + kind_of(scene.objects[object]) + ", not a mesh");
  // Matched by position, not index: STL lists every corner anew. The parity argument
  // holds all the same, since equal coordinates give equal sheared points.
  if (!is_closed(weld_vertices(*mesh)))
    throw std::invalid_argument(name + ": mesh is not closed (every edge must be shared by exactly two triangles "
                                       "of opposite orientation, vertices matched by position)");
}

namespace {

// A batch query over chunks: on a small tree ray by ray, out[k] = single(ray, t_min,
// t_max); on a big one a RayGroup at a time, grouped(group, n, out + g) for rays g ..
// g + n - 1, whose batch forms interleave the walks.
template <typename Out, typename Single, typename Grouped>
void run_by_ray_or_group(const SceneBvh& bvh, const RayBatch& rays, Out* out, const CancelFlag* cancel,
                         const Single& single, const Grouped& grouped) {
  const bool by_group = detail::walks_wait_for_memory(bvh);
  for_each_chunk(rays.count, cancel, [&](std::size_t first, std::size_t last) {
    if (!by_group) {  // straight from the batch
      for (std::size_t k = first; k < last; ++k) out[k] = single(rays.ray(k), rays.min_t(k), rays.max_t(k));
      return;
    }
    RayGroup group;
    for (std::size_t g = first; g < last; g += RayGroup::size) {
      const std::size_t n = std::min(RayGroup::size, last - g);
      for (std::size_t r = 0; r < n; ++r) group.set(r, rays.ray(g + r), rays.min_t(g + r), rays.max_t(g + r));
      grouped(group, n, out + g);
    }
  });
}

}  // namespace

void occluded(const SceneBvh& bvh, const RayBatch& rays, std::uint8_t* out, const CancelFlag* cancel) {
  run_by_ray_or_group(
      bvh, rays, out, cancel, [&](const Ray& ray, double t_min, double t_max) { return occluded(bvh, ray, t_min, t_max); },
      [&](const RayGroup& group, std::size_t n, std::uint8_t* group_out) { group.occluded(bvh, n, group_out); });
}

void count_intersections(const SceneBvh& bvh, const RayBatch& rays, std::int32_t* out, const CancelFlag* cancel) {
  run_by_ray_or_group(
      bvh, rays, out, cancel,
      [&](const Ray& ray, double t_min, double t_max) { return count_crossings(bvh, ray, t_min, t_max); },
      [&](const RayGroup& group, std::size_t n, std::int32_t* group_out) { group.count(bvh, n, -1, group_out); });
}

IntersectionList list_intersections(const SceneBvh& bvh, const RayBatch& rays, const CancelFlag* cancel) {
  // Each chunk lists its rays' crossings into its own buffer and their numbers into
  // offsets; the offsets are then summed and the buffers copied into place.
  const std::size_t chunks = (rays.count + batch_grain - 1) / batch_grain;
  std::vector<std::vector<Crossing>> buffers(chunks);
  IntersectionList list;
  list.offsets.assign(rays.count + 1, 0);
  tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t chunk) {
    check(cancel);
    std::vector<Crossing>& buffer = buffers[chunk];
    const std::size_t last = std::min(rays.count, (chunk + 1) * batch_grain);
    for (std::size_t k = chunk * batch_grain; k < last; ++k) {
      const std::size_t before = buffer.size();
      list_crossings(bvh, rays.ray(k), rays.min_t(k), rays.max_t(k), buffer);
      list.offsets[k + 1] = static_cast<std::int64_t>(buffer.size() - before);
    }
  });
  for (std::size_t k = 0; k < rays.count; ++k) list.offsets[k + 1] += list.offsets[k];
  const auto total = static_cast<std::size_t>(list.offsets[rays.count]);
  list.t.resize(total);
  list.object.resize(total);
  list.primitive.resize(total);
  tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t chunk) {
    auto at = static_cast<std::size_t>(list.offsets[chunk * batch_grain]);
    for (const Crossing& crossing : buffers[chunk]) {
      list.t[at] = crossing.t;
      list.object[at] = crossing.object;
      list.primitive[at] = crossing.triangle;
      ++at;
    }
    std::vector<Crossing>().swap(buffers[chunk]);
  });
  return list;
}

void contains(const Scene& scene, const SceneBvh& bvh, const double* points, std::size_t count, int object,
              std::uint8_t* out, const CancelFlag* cancel) {
  require_closed_mesh(scene, object);
  contains_in_checked_mesh(bvh, points, count, object, out, cancel);
}

namespace {

// Spreads the low 21 bits of x to every third bit (bit k to bit 3k).
std::uint64_t spread_bits(std::uint64_t x) {
  x &= 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffff;
  x = (x | x << 16) & 0x1f0000ff0000ff;
  x = (x | x << 8) & 0x100f00f00f00f00f;
  x = (x | x << 4) & 0x10c30c30c30c30c3;
  x = (x | x << 2) & 0x1249249249249249;
  return x;
}

// The order in which contains walks a block of points: by the Morton code of their
// position in the block's bounding box (21 bits an axis), so that points walked one
// after another are near each other and their rays (one direction for all) open the
// same nodes and packets, which the walk then finds in cache. Each point's answer is
// its own walk, so the order changes no answer. Writes the points' indices in that
// order and their coordinates gathered in it (read in order by the walks).
void morton_order(const double* points, std::size_t count, std::vector<std::uint32_t>& order,
                  std::vector<double>& ordered_points) {
  Eigen::AlignedBox3d box;
  for (std::size_t k = 0; k < count; ++k) box.extend(Eigen::Vector3d(points[3 * k], points[3 * k + 1], points[3 * k + 2]));
  const Eigen::Vector3d scale = (0x1fffff / box.sizes().cwiseMax(1e-300).array()).matrix();
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(count);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, batch_grain), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t k = range.begin(); k != range.end(); ++k) {
      std::uint64_t code = 0;
      for (int axis = 0; axis < 3; ++axis) {
        // In [0, 2^21 - 1] for any finite point; clamped all the same, NaN to 0 (a
        // non-finite point only has to be walked somewhere, and converting NaN is undefined).
        const double cell = (points[3 * k + axis] - box.min()[axis]) * scale[axis];
        const double clamped = !(cell > 0) ? 0.0 : cell < 2097151.0 ? cell : 2097151.0;
        code |= spread_bits(static_cast<std::uint64_t>(clamped)) << axis;
      }
      keyed[k] = {code, static_cast<std::uint32_t>(k)};
    }
  });
  tbb::parallel_sort(keyed.begin(), keyed.end());
  order.resize(count);
  ordered_points.resize(3 * count);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, batch_grain), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t k = range.begin(); k != range.end(); ++k) {
      order[k] = keyed[k].second;
      std::copy_n(points + 3 * std::size_t{keyed[k].second}, 3, ordered_points.data() + 3 * k);
    }
  });
}

}  // namespace

void contains_in_checked_mesh(const SceneBvh& bvh, const double* points, std::size_t count, int object,
                              std::uint8_t* out, const CancelFlag* cancel) {
  const Eigen::Vector3d direction(contains_direction[0], contains_direction[1], contains_direction[2]);
  // t > 0: the smallest positive double as t_min, since the range is inclusive.
  const double t_min = std::numeric_limits<double>::denorm_min();
  const auto inside = [&](const double* point) {
    const Ray ray{{point[0], point[1], point[2]}, direction};
    return static_cast<std::uint8_t>(count_object_crossings(bvh, ray, t_min, infinity, object) % 2);
  };
  // Ordering pays where the walks wait for memory: many points and a tree bigger than a
  // core's L2 cache (as for the interleaved first-hit walks).
  const bool big_tree = detail::walks_wait_for_memory(bvh);
  if (!big_tree || count < 4 * batch_grain) {
    for_each_chunk(count, cancel, [&](std::size_t first, std::size_t last) {
      for (std::size_t k = first; k < last; ++k) out[k] = inside(points + 3 * k);
    });
    return;
  }
  // Block by block, so that the order's own arrays stay small next to the points.
  constexpr std::size_t block = std::size_t{1} << 20;
  std::vector<std::uint32_t> order;
  std::vector<double> ordered_points;
  for (std::size_t start = 0; start < count; start += block) {
    const std::size_t size = std::min(block, count - start);
    morton_order(points + 3 * start, size, order, ordered_points);
    for_each_chunk(size, cancel, [&](std::size_t first, std::size_t last) {
      // A group of rays at a time through the batch count, which interleaves their walks.
      RayGroup group;
      std::int32_t counts[RayGroup::size];
      for (std::size_t g = first; g < last; g += RayGroup::size) {
        const std::size_t n = std::min(RayGroup::size, last - g);
        for (std::size_t r = 0; r < n; ++r) {
          const double* point = ordered_points.data() + 3 * (g + r);
          group.set(r, Ray{{point[0], point[1], point[2]}, direction}, t_min, infinity);
        }
        group.count(bvh, n, object, counts);
        for (std::size_t r = 0; r < n; ++r) out[start + order[g + r]] = static_cast<std::uint8_t>(counts[r] % 2);
      }
    });
  }
}

}  // namespace raycast
