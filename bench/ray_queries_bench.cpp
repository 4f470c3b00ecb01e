// The ray queries side by side on the same rays: first hit (intersect_scene_bvh),
// occluded, count_intersections, list_intersections and contains, in Mrays/s,
// medians of interleaved rounds. A benchmark that prints figures, not a test.
//
//   raycast_queries_bench [ALONG] [ROUNDS]   (a torus knot of 64 * ALONG triangles; 5120: 327,680)

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <random>
#include <variant>
#include <vector>

#include <tbb/parallel_for.h>

#include "raycast/bvh.h"
#include "raycast/mesh_gen.h"
#include "raycast/ray_queries.h"

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  using namespace raycast;
  const int along = argc > 1 ? std::atoi(argv[1]) : 5120;
  const int rounds = argc > 2 ? std::atoi(argv[2]) : 5;
  if (along < 3 || rounds < 1) {
    std::fprintf(stderr, "raycast_queries_bench: ALONG must be >= 3 and ROUNDS >= 1\n");
    return 2;
  }
  Scene scene;
  scene.objects.push_back(make_torus_knot(2, 3, 1.0, 0.16, along, 32));
  const SceneBvh bvh = build_scene_bvh(scene);

  // 10^6 incoherent rays: origins uniform in the knot's box grown by half, directions uniform on the sphere.
  const std::size_t n = 1000000;
  std::mt19937_64 random(1);
  std::uniform_real_distribution<double> box(-1.5, 1.5);
  std::normal_distribution<double> normal;
  std::vector<double> origins(3 * n), directions(3 * n);
  for (std::size_t k = 0; k < 3 * n; ++k) {
    origins[k] = box(random) * (k % 3 == 2 ? 0.5 : 1);
    directions[k] = normal(random);
  }
  const double t_min = 0, t_max = std::numeric_limits<double>::infinity();
  const RayBatch batch{n, origins.data(), 3, directions.data(), 3, &t_min, 0, &t_max, 0};
  std::vector<std::uint8_t> bytes(n);
  std::vector<std::int32_t> counts(n);

  std::vector<double> first_hit_s, occluded_s, count_s, list_s, contains_s, closed_s;
  for (int round = 0; round < rounds; ++round) {
    auto start = std::chrono::steady_clock::now();
    tbb::parallel_for(std::size_t{0}, n,
                      [&](std::size_t k) { bytes[k] = intersect_scene_bvh(bvh, batch.ray(k), 0).has_value(); });
    first_hit_s.push_back(seconds_since(start));
    start = std::chrono::steady_clock::now();
    occluded(bvh, batch, bytes.data());
    occluded_s.push_back(seconds_since(start));
    start = std::chrono::steady_clock::now();
    count_intersections(bvh, batch, counts.data());
    count_s.push_back(seconds_since(start));
    start = std::chrono::steady_clock::now();
    const IntersectionList list = list_intersections(bvh, batch);
    list_s.push_back(seconds_since(start));
    start = std::chrono::steady_clock::now();
    contains(scene, bvh, origins.data(), n, 0, bytes.data());
    contains_s.push_back(seconds_since(start));
    start = std::chrono::steady_clock::now();
    if (!is_closed(std::get<Mesh>(scene.objects[0]))) return 1;
    closed_s.push_back(seconds_since(start));
  }
  const auto rate = [&](const std::vector<double>& s) { return n / median(s) / 1e6; };
  std::printf("triangles %zu, rays %zu, rounds %d (medians)\n", std::get<Mesh>(scene.objects[0]).triangles.size(), n,
              rounds);
  std::printf("first hit %.2f Mrays/s | occluded %.2f | count_intersections %.2f | list_intersections %.2f | "
              "contains %.2f (is_closed %.0f ms of it)\n",
              rate(first_hit_s), rate(occluded_s), rate(count_s), rate(list_s), rate(contains_s),
              1000 * median(closed_s));
  return 0;
}
