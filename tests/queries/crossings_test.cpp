// The exact crossing test: its exact sign, its tie-breaking on shared edges and
// vertices, exact parity on closed meshes, and the BVH walk against the exhaustive loop.

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <tbb/parallel_for.h>

#include "bvh/bvh_traverse_kernel.h"
#include "queries/crossings_avx2.h"
#include "support/closed_shapes.h"
#include "support/test_support.h"
#include "raycast/bvh.h"
#include "raycast/crossings.h"
#include "raycast/mesh_gen.h"

namespace raycast {
namespace {

using Eigen::Vector3d;
using testing::ClosedShape;

constexpr double infinity = std::numeric_limits<double>::infinity();

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

// The kernels whose crossing walks differ: under the SIMD kernels (avx512 differs from
// avx2 only in first-hit bundles) the BVH's crossing walks filter packets with AVX2,
// under the generic one they test every triangle exactly; each must give the
// exhaustive loop's crossings.
std::vector<detail::TraversalKernel> available_kernels() {
  std::vector<detail::TraversalKernel> kernels{detail::TraversalKernel::generic};
  if (detail::traversal_kernel_available(detail::TraversalKernel::avx2)) kernels.push_back(detail::TraversalKernel::avx2);
  return kernels;
}

// The sign of a * b - c * d for integers below 2^53, in 128-bit integers (independent of the tested code).
int integer_sign(std::int64_t a, std::int64_t b, std::int64_t c, std::int64_t d) {
  __extension__ typedef __int128 Int;
  const Int exact = static_cast<Int>(a) * b - static_cast<Int>(c) * d;
  return (exact > 0) - (exact < 0);
}

TEST(ProductDifferenceSign, AgreesWithIntegerArithmeticOnNearCancellations) {
  std::mt19937_64 random(8);
  std::uniform_int_distribution<std::int64_t> any(-(std::int64_t{1} << 53) + 1, (std::int64_t{1} << 53) - 1);
  std::uniform_int_distribution<int> nudge(-3, 3), scale(-600, 600);
  int wrong = 0, naive_wrong = 0;
  for (int k = 0; k < 200000; ++k) {
    const std::int64_t a = any(random), b = any(random), c = any(random) | 1;
    // d near a * b / c, so that the products cancel to within a few units of c.
    const double ratio = static_cast<double>(a) * static_cast<double>(b) / static_cast<double>(c);
    if (!(std::abs(ratio) < 0x1p53)) continue;
    const std::int64_t d = static_cast<std::int64_t>(ratio) + nudge(random);
    if (std::abs(d) >= (std::int64_t{1} << 53)) continue;
    const int expected = integer_sign(a, b, c, d);
    // Scaling a and c by the same power of two keeps every sign (and tries large and tiny exponents).
    const int e = scale(random);
    const double sa = std::ldexp(static_cast<double>(a), e), sc = std::ldexp(static_cast<double>(c), e);
    if (product_difference_sign(sa, static_cast<double>(b), sc, static_cast<double>(d)) != expected) ++wrong;
    const double naive = sa * static_cast<double>(b) - sc * static_cast<double>(d);
    if ((naive > 0) - (naive < 0) != expected) ++naive_wrong;
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(naive_wrong, 1000);  // the inputs are hard: plain double arithmetic gets many wrong
}

TEST(ProductDifferenceSign, ExactAtTheEdgesOfTheDoubleRange) {
  // (1 + 2^-30)(1 - 2^-30) = 1 - 2^-60 < 1, which rounds to 1 in double.
  EXPECT_EQ(product_difference_sign(1 + 0x1p-30, 1 - 0x1p-30, 1, 1), -1);
  EXPECT_EQ(product_difference_sign(1, 1, 1 + 0x1p-30, 1 - 0x1p-30), 1);
  // Products that overflow double.
  EXPECT_EQ(product_difference_sign(1e200, 1e200, 1e200, std::nextafter(1e200, 0.0)), 1);
  EXPECT_EQ(product_difference_sign(1e300, -1e300, 1e300, -1e300), 0);
  // Products below the smallest double.
  const double tiny = 0x1p-600;
  EXPECT_EQ(product_difference_sign(tiny, 3 * tiny, tiny, std::nextafter(3 * tiny, 1.0)), -1);
  EXPECT_EQ(product_difference_sign(tiny, 3 * tiny, 3 * tiny, tiny), 0);
  EXPECT_EQ(product_difference_sign(0, 5, 0, -7), 0);
}

// The icosphere is closed, wound outward (positive volume, near the ball's) and convex.
TEST(Icosphere, IsAClosedOutwardConvexPolyhedron) {
  const Mesh ball = make_icosphere({1, 2, 3}, 2, 3);
  EXPECT_EQ(ball.triangles.size(), 1280u);
  EXPECT_EQ(ball.vertices.size(), 642u);
  double volume = 0;
  for (const auto& f : ball.triangles) {
    const Vector3d a = ball.vertices[f[0]] - Vector3d(1, 2, 3), b = ball.vertices[f[1]] - Vector3d(1, 2, 3),
                   c = ball.vertices[f[2]] - Vector3d(1, 2, 3);
    volume += a.dot(b.cross(c)) / 6;
    const Vector3d normal = (b - a).cross(c - a);
    for (const Vector3d& v : ball.vertices) ASSERT_LE(normal.dot(v - Vector3d(1, 2, 3) - a), 1e-12);
  }
  EXPECT_NEAR(volume, 4.0 / 3 * std::numbers::pi * 8, 0.05 * 4.0 / 3 * std::numbers::pi * 8);
}

// A scene of one mesh.
Scene scene_of(const Mesh& mesh) {
  Scene scene;
  scene.objects.push_back(mesh);
  return scene;
}

// A flat grid of n x n unit squares in the plane z = 0, two triangles each; flip
// reverses every other triangle (a mesh that is not consistently oriented).
Mesh flat_grid(int n, bool flip) {
  Mesh mesh;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) mesh.vertices.emplace_back(x, y, 0);
  const auto at = [&](int x, int y) { return static_cast<std::int32_t>(y * (n + 1) + x); };
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      mesh.triangles.push_back({at(x, y), at(x + 1, y), at(x + 1, y + 1)});
      if (flip)
        mesh.triangles.push_back({at(x, y), at(x, y + 1), at(x + 1, y + 1)});
      else
        mesh.triangles.push_back({at(x, y), at(x + 1, y + 1), at(x, y + 1)});
    }
  return mesh;
}

// Through the inner vertices and edges of a flat sheet, every ray crosses it once:
// never zero times (a crack), never twice (an edge counted by both triangles).
TEST(Crossings, ExactlyOneTriangleOwnsAnInnerEdgeOrVertex) {
  for (const bool flip : {false, true}) {
    const Scene scene = scene_of(flat_grid(4, flip));
    const SceneBvh bvh = build_scene_bvh(scene);
    int wrong = 0, rays = 0;
    for (int y2 = 1; y2 < 8; ++y2)
      for (int x2 = 1; x2 < 8; ++x2) {
        // Vertices, edge midpoints (axis edges and diagonals) and square centres, all exact.
        const Vector3d target(x2 / 2.0, y2 / 2.0, 0);
        for (const Vector3d& from : {Vector3d(target.x(), target.y(), 1), Vector3d(0.3, 0.7, 2), Vector3d(5, -1, -3),
                                     Vector3d(target.x() + 1, target.y(), 1), Vector3d(target.x() - 1, target.y() - 1, -1)}) {
          const Ray ray{from, target - from};
          ++rays;
          if (count_crossings(scene, ray, 0, infinity) != 1) ++wrong;
          if (count_crossings(bvh, ray, 0, infinity) != 1) ++wrong;
        }
      }
    EXPECT_EQ(wrong, 0) << "of " << rays << " rays" << (flip ? " (mixed orientation)" : "");
  }
}

// The sheet seen edge-on: the ray runs inside its plane, through its vertices and
// along its edges; a triangle seen edge-on is never crossed.
TEST(Crossings, TrianglesSeenEdgeOnAreNeverCrossed) {
  const Scene scene = scene_of(flat_grid(3, false));
  for (const Ray& ray : {Ray{{-1, 1, 0}, {1, 0, 0}}, Ray{{-1, -1, 0}, {1, 1, 0}}, Ray{{1.5, -2, 0}, {0, 1, 0}}})
    EXPECT_EQ(count_crossings(scene, ray, 0, infinity), 0);
}

// Every triangle of a closed mesh from a ray through every vertex and every edge
// midpoint, from points inside and outside: odd counts from inside, even from
// outside, by the exhaustive loop and through the BVH (the same crossings).
TEST(Crossings, ParityIsExactThroughEveryVertexAndEdge) {
  for (const ClosedShape& shape : testing::closed_shapes()) {
    const Scene scene = scene_of(shape.mesh);
    const SceneBvh bvh = build_scene_bvh(scene);
    const std::vector<Vector3d> targets = testing::vertices_and_edge_midpoints(shape.mesh);
    for (const auto kernel : available_kernels())
    for (const bool from_inside : {true, false}) {
      detail::limit_traversal_kernel(kernel);
      const std::vector<Vector3d>& origins = from_inside ? shape.inside : shape.outside;
      // At most 6 origins per shape and side (the voxel shape has many), spread over the list.
      const std::size_t step = origins.size() > 6 ? origins.size() / 6 : 1;
      for (std::size_t o = 0; o < origins.size(); o += step) {
        const Vector3d origin = origins[o];
        std::vector<int> wrong_parity(targets.size()), differing(targets.size());
        tbb::parallel_for(std::size_t{0}, targets.size(), [&](std::size_t k) {
          const Ray ray{origin, targets[k] - origin};
          std::vector<Crossing> walked;
          list_crossings(bvh, ray, 0, infinity, walked);
          const int count = count_crossings(bvh, ray, 0, infinity);
          wrong_parity[k] = count % 2 != (from_inside ? 1 : 0) || static_cast<int>(walked.size()) != count;
          if (k % 7 != 0) return;  // the exhaustive loop on a seventh of them (it is slow)
          const std::vector<Crossing> exhaustive = list_crossings(scene, ray, 0, infinity);
          bool same = exhaustive.size() == walked.size();
          for (std::size_t c = 0; same && c < exhaustive.size(); ++c)
            same = bits(exhaustive[c].t) == bits(walked[c].t) && exhaustive[c].triangle == walked[c].triangle;
          differing[k] = !same;
        });
        int wrong = 0, differ = 0;
        for (std::size_t k = 0; k < targets.size(); ++k) wrong += wrong_parity[k], differ += differing[k];
        EXPECT_EQ(wrong, 0) << shape.name << ": of " << targets.size() << " rays from " << origin.transpose()
                            << (from_inside ? " (inside)" : " (outside)");
        EXPECT_EQ(differ, 0) << shape.name << ": BVH against exhaustive, rays from " << origin.transpose()
                             << ", kernel " << static_cast<int>(kernel);
      }
    }
  }
  detail::limit_traversal_kernel(detail::TraversalKernel::avx512);
}

// Along the grid lines of the voxel shape: rays that lie in face planes and run
// through rows of vertices and along edges, from grid points inside and outside.
TEST(Crossings, ParityIsExactAlongGridLinesOfCoplanarFaces) {
  const ClosedShape shape = testing::voxel_shape();
  const Scene scene = scene_of(shape.mesh);
  const SceneBvh bvh = build_scene_bvh(scene);
  const Vector3d directions[] = {{1, 0, 0}, {0, -1, 0}, {0, 0, 1}, {1, 1, 0}, {-1, 0, 1}, {1, 1, 1}, {-1, 2, 1}, {0.5, -1, 0}};
  // Grid points inside: every cube around them present; outside: in the tunnel's and notch's grid.
  const Vector3d inside[] = {{1, 3, 1}, {3, 1, 2}, {1, 0.5, 1.5}, {2.5, 2, 1}};
  const Vector3d outside[] = {{1.5, 1.5, 1}, {4, 4, 2}, {-1, 2, 1}, {1.5, 1.5, 0}};
  int wrong = 0;
  for (const Vector3d& d : directions) {
    for (const Vector3d& o : inside) {
      const Ray ray{o, d};
      wrong += count_crossings(scene, ray, 0, infinity) % 2 != 1;
      wrong += count_crossings(bvh, ray, 0, infinity) % 2 != 1;
    }
    for (const Vector3d& o : outside) {
      const Ray ray{o, d};
      wrong += count_crossings(scene, ray, 0, infinity) % 2 != 0;
      wrong += count_crossings(bvh, ray, 0, infinity) % 2 != 0;
    }
  }
  EXPECT_EQ(wrong, 0);
}

// 10^5 random rays from random points inside the closed shapes: every count is odd.
TEST(Crossings, RandomRaysFromInsideHaveOddParity) {
  std::mt19937_64 random(5);
  std::uniform_real_distribution<double> unit(0, 1), sym(-1, 1);
  for (const ClosedShape& shape : testing::closed_shapes()) {
    const Scene scene = scene_of(shape.mesh);
    const SceneBvh bvh = build_scene_bvh(scene);
    std::vector<Ray> rays(20000);
    for (Ray& ray : rays) {
      ray.origin = shape.random_inside(Vector3d(unit(random), unit(random), unit(random)));
      do ray.direction = Vector3d(sym(random), sym(random), sym(random));
      while (ray.direction.norm() > 1 || ray.direction.norm() < 1e-3);
    }
    std::vector<int> wrong(rays.size());
    tbb::parallel_for(std::size_t{0}, rays.size(), [&](std::size_t k) {
      wrong[k] = count_crossings(bvh, rays[k], 0, infinity) % 2 != 1;
      if (k % 20 == 0) wrong[k] += count_crossings(scene, rays[k], 0, infinity) % 2 != 1;
    });
    int total = 0;
    for (const int w : wrong) total += w;
    EXPECT_EQ(total, 0) << shape.name;
  }
}

TEST(Crossings, SpheresCountEachRootAndTangentsTwice) {
  Scene scene;
  scene.objects.push_back(Sphere{{0, 0, 0}, 1});
  EXPECT_EQ(count_crossings(scene, Ray{{0, 0, 5}, {0, 0, -1}}, 0, infinity), 2);  // through
  EXPECT_EQ(count_crossings(scene, Ray{{0, 0, 0.5}, {0, 0, -1}}, 0, infinity), 1);  // from inside
  EXPECT_EQ(count_crossings(scene, Ray{{0, 0, 5}, {0, 0, 1}}, 0, infinity), 0);   // away
  EXPECT_EQ(count_crossings(scene, Ray{{0, 0, 5}, {0, 0, -1}}, 4.5, 6.5), 1);     // the far root only
  // Tangent: the quadratic's double root, once per root.
  const std::vector<Crossing> tangent = list_crossings(scene, Ray{{1, 0, 5}, {0, 0, -1}}, 0, infinity);
  ASSERT_EQ(tangent.size(), 2u);
  EXPECT_EQ(tangent[0].t, 5);
  EXPECT_EQ(tangent[1].t, 5);
}

TEST(Crossings, PlanesAndTrianglesCountOnceInRange) {
  Scene scene;
  scene.objects.push_back(Plane{{0, 0, 0}, {0, 0, 1}});
  scene.objects.push_back(Triangle{{Vector3d(-1, -1, 1), Vector3d(1, -1, 1), Vector3d(0, 1, 1)}});
  scene.objects.push_back(Sphere{{0, 0, -3}, 1});
  const Ray down{{0, 0, 5}, {0, 0, -1}};
  const std::vector<Crossing> all = list_crossings(scene, down, 0, infinity);
  ASSERT_EQ(all.size(), 4u);
  EXPECT_EQ(all[0].object, 1);
  EXPECT_EQ(all[0].t, 4);
  EXPECT_EQ(all[1].object, 0);
  EXPECT_EQ(all[1].t, 5);
  EXPECT_EQ(all[2].object, 2);
  EXPECT_EQ(all[2].t, 7);
  EXPECT_EQ(all[3].t, 9);
  EXPECT_EQ(count_crossings(scene, down, 4, 5), 2);  // inclusive at both ends
  EXPECT_EQ(count_crossings(scene, down, std::nextafter(4.0, 5.0), std::nextafter(5.0, 4.0)), 0);
  EXPECT_EQ(count_crossings(scene, Ray{{0, 0, 5}, {1, 0, 0}}, 0, infinity), 0);  // parallel to the plane
}

// Random scenes of every kind of object: the BVH's crossings are the exhaustive
// loop's, bit for bit and in the same order, for random rays and ranges, rays at
// corners, and rays the float walk cannot vouch for.
TEST(Crossings, BvhListsWhatTheExhaustiveLoopLists) {
  std::mt19937_64 random(11);
  std::uniform_real_distribution<double> unit(0, 1), sym(-1, 1);
  for (int trial = 0; trial < 6; ++trial) {
    // Odd trials: every triangle corner a float, so the tree holds float packets (small as it is).
    const bool float_corners = trial % 2 == 1;
    std::optional<testing::FloatCornersWheneverExact> whenever_exact;
    if (float_corners) whenever_exact.emplace();
    const auto corners = [&](Mesh mesh) { return float_corners ? testing::with_float_corners(std::move(mesh)) : mesh; };
    Scene scene;
    scene.objects.push_back(corners(make_random_soup(300, 100 + trial)));
    scene.objects.push_back(Sphere{{0.5, 0.5, 0.5}, 0.2});
    scene.objects.push_back(Plane{{0, 0, 0.3}, Vector3d(0.1, 0.2, 1).normalized()});
    scene.objects.push_back(Triangle{{Vector3d(0, 0, 0), Vector3d(1, 0, float_corners ? 0.25 : 0.2),
                                      Vector3d(0, 1, float_corners ? 0.375 : 0.4)}});
    Mesh ball = corners(make_icosphere({0.3, 0.6, 0.4}, 0.25, 2));
    scene.objects.push_back(ball);
    scene.objects.push_back(Sphere{{0.8, 0.2, 0.7}, 1e-3});
    Mesh bad = corners(make_random_soup(3, 7));
    bad.vertices[0].x() = std::numeric_limits<double>::quiet_NaN();  // a loose primitive
    scene.objects.push_back(bad);
    const SceneBvh bvh = build_scene_bvh(scene);
    ASSERT_EQ(bvh.float_packets.empty(), !float_corners) << "trial " << trial;

    std::vector<Ray> rays;
    std::vector<std::pair<double, double>> ranges;
    for (int k = 0; k < 3000; ++k) {
      const Vector3d origin(2 * sym(random), 2 * sym(random), 2 * sym(random));
      Vector3d direction(sym(random), sym(random), sym(random));
      if (k % 3 == 0) direction = ball.vertices[k % ball.vertices.size()] - origin;  // at a vertex
      if (k % 3 == 1) direction = std::get<Mesh>(scene.objects[0]).vertices[k % 900] - origin;
      rays.push_back({origin, direction});
      const double t_min = k % 2 ? 0 : unit(random);
      ranges.emplace_back(t_min, k % 4 ? infinity : t_min + 2 * unit(random));
    }
    rays.push_back({{1e30, 0, 0}, {-1, 0.1, 0.2}});  // too far for the float walk
    ranges.emplace_back(0, infinity);
    rays.push_back({{0.5, 0.5, 2}, {0, 0, -1e-200}});  // a direction too short for it
    ranges.emplace_back(0, infinity);
    for (const auto kernel : available_kernels()) {
    detail::limit_traversal_kernel(kernel);
    std::vector<int> differing(rays.size()), crossings(rays.size());
    tbb::parallel_for(std::size_t{0}, rays.size(), [&](std::size_t k) {
      const auto [t_min, t_max] = ranges[k];
      const std::vector<Crossing> expected = list_crossings(scene, rays[k], t_min, t_max);
      std::vector<Crossing> actual{{-1, -1, -1}};  // appended to, not replaced
      list_crossings(bvh, rays[k], t_min, t_max, actual);
      bool same = actual.size() == expected.size() + 1 && count_crossings(bvh, rays[k], t_min, t_max) ==
                                                                static_cast<int>(expected.size());
      for (std::size_t c = 0; same && c < expected.size(); ++c)
        same = bits(actual[c + 1].t) == bits(expected[c].t) && actual[c + 1].object == expected[c].object &&
               actual[c + 1].triangle == expected[c].triangle && expected[c].t >= t_min && expected[c].t <= t_max &&
               (c == 0 || !crossing_before(expected[c], expected[c - 1]));
      differing[k] = !same;
      crossings[k] = static_cast<int>(expected.size());
    });
    int differ = 0, total = 0;
    for (std::size_t k = 0; k < rays.size(); ++k) differ += differing[k], total += crossings[k];
    EXPECT_EQ(differ, 0) << "trial " << trial << ", kernel " << static_cast<int>(kernel);
    EXPECT_GT(total, 1000);  // the rays do cross things
    }
  }
  detail::limit_traversal_kernel(detail::TraversalKernel::avx512);
}

// The batch count (interleaved walks on a tree bigger than 2 MiB) gives every ray the
// single-ray count, for all objects and for one, with every kind of range and rays the
// float walk cannot vouch for; a sample of rays also against the exhaustive loop.
TEST(Crossings, BatchCountsOfABigTreeAreTheSingleRayCounts) {
  // Double corners, then float corners: both packet forms.
  for (const bool float_corners : {false, true}) {
    const auto corners = [&](Mesh mesh) { return float_corners ? testing::with_float_corners(std::move(mesh)) : mesh; };
    Scene scene;
    scene.objects.push_back(Plane{{0, 0, 0.2}, Vector3d(0.1, 0.2, 1).normalized()});
    const Mesh ball = corners(make_icosphere({0, 0, 0}, 1, 6));
    scene.objects.push_back(ball);
    scene.objects.push_back(corners(make_random_soup(2000, 5)));
    scene.objects.push_back(Sphere{{0.2, 0.1, 0.3}, 0.4});
    Mesh bad = corners(make_random_soup(3, 7));
    bad.vertices[0].x() = std::numeric_limits<double>::quiet_NaN();  // a loose primitive
    scene.objects.push_back(bad);
    const SceneBvh bvh = build_scene_bvh(scene);
    ASSERT_GT(bvh_memory_bytes(bvh), std::size_t{2} << 20);  // big enough for interleaved walks
    ASSERT_EQ(bvh.float_packets.empty(), !float_corners);
    std::mt19937_64 random(29);
    std::uniform_real_distribution<double> unit(0, 1), sym(-1.5, 1.5);
    std::vector<Ray> rays;
    std::vector<double> t_min, t_max;
    for (int k = 0; k < 5000; ++k) {
      const Vector3d origin(sym(random), sym(random), sym(random));
      Vector3d direction(sym(random), sym(random), sym(random));
      if (k % 3 == 0) direction = ball.vertices[k % ball.vertices.size()] - origin;  // at a vertex
      rays.push_back({origin, direction});
      const double low = k % 2 ? 0 : unit(random);
      t_min.push_back(low);
      t_max.push_back(k % 4 ? infinity : low + 2 * unit(random));
    }
    t_min[10] = 2, t_max[10] = 1;                                   // an empty range
    t_min[11] = std::numeric_limits<double>::quiet_NaN();           // no range at all
    rays.push_back({{1e30, 0, 0}, {-1, 0.1, 0.2}});                 // too far for the float walk
    rays.push_back({{0.1, 0.1, 2}, {0, 0, -1e-200}});              // a direction too short for it
    for (int k = 0; k < 2; ++k) t_min.push_back(0), t_max.push_back(infinity);
    for (const auto kernel : available_kernels()) {
      detail::limit_traversal_kernel(kernel);
      for (const int only_object : {-1, 1, 2, 4}) {
        std::vector<std::int32_t> batch(rays.size(), -7);
        constexpr std::size_t chunk = 300;  // several chunks, the last one short
        tbb::parallel_for(std::size_t{0}, (rays.size() + chunk - 1) / chunk, [&](std::size_t c) {
          const std::size_t first = c * chunk, size = std::min(chunk, rays.size() - first);
          count_crossings(bvh, std::span(rays).subspan(first, size), std::span(t_min).subspan(first, size),
                          std::span(t_max).subspan(first, size), only_object, batch.data() + first);
        });
        int differ = 0, total = 0;
        for (std::size_t k = 0; k < rays.size(); ++k) {
          const std::int32_t single = only_object < 0 ? count_crossings(bvh, rays[k], t_min[k], t_max[k])
                                                      : count_object_crossings(bvh, rays[k], t_min[k], t_max[k], only_object);
          differ += batch[k] != single;
          total += single;
        }
        EXPECT_EQ(differ, 0) << "object " << only_object << ", kernel " << static_cast<int>(kernel)
                             << (float_corners ? ", float corners" : "");
        EXPECT_GT(total, only_object == 4 ? 0 : 500);
        EXPECT_EQ(batch[10], 0);
        EXPECT_EQ(batch[11], 0);
        if (only_object < 0) {
          for (std::size_t k = 0; k < rays.size(); k += 25)
            EXPECT_EQ(batch[k], count_crossings(scene, rays[k], t_min[k], t_max[k])) << "ray " << k;
        }
      }
    }
    detail::limit_traversal_kernel(detail::TraversalKernel::avx512);
  }
}

// The crossing's t is intersect_triangle's, bit for bit, however the corners are listed.
TEST(Crossings, TriangleDepthIsTheFirstHitDepth) {
  std::mt19937_64 random(3);
  std::uniform_real_distribution<double> sym(-1, 1);
  int compared = 0, differing = 0;
  for (int k = 0; k < 20000; ++k) {
    const Vector3d a(sym(random), sym(random), sym(random)), b(sym(random), sym(random), sym(random)),
        c(sym(random), sym(random), sym(random));
    // Aimed near the triangle, so that most rays cross it.
    const Vector3d origin(2 * sym(random), 2 * sym(random), 2 * sym(random));
    const Vector3d aim = (a + b + c) / 3 + 0.3 * Vector3d(sym(random), sym(random), sym(random));
    const Ray ray{origin, aim - origin};
    const CrossingRay r = make_crossing_ray(ray);
    const auto crossed = cross_triangle(r, a.data(), b.data(), c.data());
    const auto reversed = cross_triangle(r, c.data(), b.data(), a.data());
    const auto hit = intersect_triangle(a, b, c, ray, -infinity);
    if (!crossed || !hit) continue;
    ++compared;
    if (!reversed || bits(*crossed) != bits(*hit) || bits(*reversed) != bits(*hit)) ++differing;
  }
  EXPECT_GT(compared, 1000);
  EXPECT_EQ(differing, 0);
}

// The AVX2 crossing filter's verdicts on packets against cross_triangle's, lane by lane.
struct FilterTally {
  int crossed = 0, uncrossed = 0, rejected = 0, kept_uncrossed = 0, wrong = 0;
  void add(const BvhPacket& packet, const CrossingRay& ray) {
    const unsigned candidates = detail::crossing_candidates_avx2(packet, ray);
    for (int k = 0; k < bvh_packet_width; ++k) {
      const double a[3] = {packet.a[0][k], packet.a[1][k], packet.a[2][k]};
      const double b[3] = {packet.b[0][k], packet.b[1][k], packet.b[2][k]};
      const double c[3] = {packet.c[0][k], packet.c[1][k], packet.c[2][k]};
      const bool is_crossed = cross_triangle(ray, a, b, c).has_value();
      const bool kept = candidates >> k & 1;
      crossed += is_crossed;
      uncrossed += !is_crossed;
      rejected += !kept;
      kept_uncrossed += !is_crossed && kept;
      wrong += is_crossed && !kept;  // a crossing the filter would have skipped
    }
  }
};

// The AVX2 filter in front of the exact crossing test never rejects a triangle that
// cross_triangle crosses: packets of four random triangles far from the origin (large
// products), rays aimed at a rounded point of an edge or a corner, so that edge
// functions cancel to within rounding and their float signs are often wrong.
TEST(Crossings, Avx2FilterNeverRejectsACrossedTriangle) {
  if (!detail::traversal_kernel_available(detail::TraversalKernel::avx2)) GTEST_SKIP() << "no AVX2 on this CPU";
  std::mt19937_64 random(29);
  std::uniform_real_distribution<double> unit(0, 1), sym(-1, 1);
  FilterTally tally;
  for (int trial = 0; trial < 100000; ++trial) {
    BvhPacket packet{};
    const Vector3d offset = 1000 * Vector3d(sym(random), sym(random), sym(random));
    Vector3d corners[4][3];
    for (int lane = 0; lane < bvh_packet_width; ++lane) {
      for (auto& corner : corners[lane]) corner = offset + Vector3d(sym(random), sym(random), sym(random));
      for (int axis = 0; axis < 3; ++axis) {
        packet.a[axis][lane] = corners[lane][0][axis];
        packet.b[axis][lane] = corners[lane][1][axis];
        packet.c[axis][lane] = corners[lane][2][axis];
      }
      packet.object[lane] = 0, packet.triangle[lane] = lane;
    }
    // At a point of one triangle's edge (or at a corner, s = 0), from a random origin.
    const int lane = trial % 4, edge = (trial / 4) % 3;
    const double s = trial % 5 == 0 ? 0 : unit(random);
    const Vector3d target = corners[lane][edge] + s * (corners[lane][(edge + 1) % 3] - corners[lane][edge]);
    const Vector3d origin = offset + 20 * Vector3d(sym(random), sym(random), sym(random));
    const CrossingRay ray = make_crossing_ray({origin, target - origin});
    tally.add(packet, ray);
  }
  EXPECT_EQ(tally.wrong, 0);
  EXPECT_GT(tally.crossed, 50000);                         // the aimed rays do cross their triangles' edges
  EXPECT_GT(tally.rejected, tally.uncrossed * 9 / 10);  // and the filter rejects most of what is not crossed
}

// The same where only exact signs can tell: the ray is the z axis, so the sheared
// corners are the corners' own x and y, and one edge of every triangle passes within
// rounding of the ray (its edge function cancels to a few ulps, either sign, and its
// float value is often exactly zero when the exact one is not), the third corner off
// that line, in either orientation; the triangle is crossed exactly when that edge
// function's exact sign agrees with the other two.
TEST(Crossings, Avx2FilterIsExactOnNearCancellingEdges) {
  if (!detail::traversal_kernel_available(detail::TraversalKernel::avx2)) GTEST_SKIP() << "no AVX2 on this CPU";
  std::mt19937_64 random(31);
  std::uniform_real_distribution<double> unit(1, 2);
  std::uniform_int_distribution<int> nudge(-4, 4), exponent(-30, 30);
  const CrossingRay ray = make_crossing_ray({{0, 0, 0}, {0, 0, 1}});
  FilterTally tally;
  for (int trial = 0; trial < 50000; ++trial) {
    BvhPacket packet{};
    for (int lane = 0; lane < bvh_packet_width; ++lane) {
      const double scale = std::ldexp(1.0, exponent(random));
      const double bx = scale * unit(random), by = scale * unit(random), cy = -scale * unit(random);
      double cx = cy * bx / by;  // c on the line through the origin and b, rounded
      for (int k = nudge(random); k != 0; k += k > 0 ? -1 : 1) cx = std::nextafter(cx, k > 0 ? infinity : -infinity);
      double corners[3][3] = {{-4 * (bx + cx) - 1, -4 * (by + cy), 1}, {bx, by, 1}, {cx, cy, 1}};
      if (trial % 2) std::swap(corners[1], corners[2]);  // the other orientation
      for (int axis = 0; axis < 3; ++axis) {
        packet.a[axis][lane] = corners[0][axis];
        packet.b[axis][lane] = corners[1][axis];
        packet.c[axis][lane] = corners[2][axis];
      }
    }
    tally.add(packet, ray);
  }
  EXPECT_EQ(tally.wrong, 0);
  EXPECT_GT(tally.crossed, 40000);         // about half the triangles are crossed
  EXPECT_GT(tally.uncrossed, 40000);       // and half not,
  EXPECT_GT(tally.kept_uncrossed, 1000);  // of which the float signs cannot settle many
}

}  // namespace
}  // namespace raycast
