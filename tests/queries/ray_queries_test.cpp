// The batch queries: occluded against first_hit, count and list against the
// single-ray crossings, contains against an exact plane test, closedness, thread
// count independence and cancelling.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include <Eigen/Geometry>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "bvh/bvh_traverse_kernel.h"
#include "support/closed_shapes.h"
#include "support/test_support.h"
#include "raycast/bvh.h"
#include "raycast/cast_rays.h"
#include "raycast/crossings.h"
#include "raycast/first_hit.h"
#include "raycast/limits.h"
#include "raycast/mesh_gen.h"
#include "raycast/ray_queries.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

constexpr double infinity = std::numeric_limits<double>::infinity();

// Rays as the arrays a RayBatch reads, with one t range per ray.
struct RayArrays {
  std::vector<double> origins, directions, t_min, t_max;

  void add(const Ray& ray, double from, double to) {
    for (int k = 0; k < 3; ++k) origins.push_back(ray.origin[k]), directions.push_back(ray.direction[k]);
    t_min.push_back(from);
    t_max.push_back(to);
  }
  RayBatch batch() const {
    RayBatch b;
    b.count = t_min.size();
    b.origins = origins.data();
    b.origin_stride = 3;
    b.directions = directions.data();
    b.t_min = t_min.data();
    b.t_min_stride = 1;
    b.t_max = t_max.data();
    b.t_max_stride = 1;
    return b;
  }
};

// A scene of every kind of object, with a mesh whose vertices rays can aim at.
Scene mixed_scene() {
  Scene scene;
  scene.objects.push_back(make_random_soup(400, 21));
  scene.objects.push_back(Sphere{{0.5, 0.5, 0.5}, 0.2});
  scene.objects.push_back(Plane{{0, 0, -0.5}, Vector3d(0.1, -0.2, 1).normalized()});
  scene.objects.push_back(Triangle{{Vector3d(0, 0, 1), Vector3d(1, 0, 1.2), Vector3d(0, 1, 1.4)}});
  scene.objects.push_back(make_icosphere({0.3, 0.6, 0.4}, 0.25, 2));
  return scene;
}

// The mixed scene with float corners: a tree of float packets (the sphere's doubles as bits).
Scene float_mixed_scene() {
  Scene scene = mixed_scene();
  for (Object& object : scene.objects) {
    if (auto* mesh = std::get_if<Mesh>(&object)) *mesh = testing::with_float_corners(*mesh);
    if (auto* single = std::get_if<Triangle>(&object))
      for (Vector3d& corner : single->corners) corner = testing::float_point(corner);
  }
  return scene;
}

// Random rays into the mixed scene, a third aimed at mesh vertices, with random ranges.
RayArrays mixed_rays(const Scene& scene, int count, std::uint64_t seed) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> unit(0, 1), sym(-1, 1);
  const Mesh& ball = std::get<Mesh>(scene.objects[4]);
  RayArrays rays;
  for (int k = 0; k < count; ++k) {
    const Vector3d origin(2 * sym(random), 2 * sym(random), 2 * sym(random));
    Vector3d direction(sym(random), sym(random), sym(random));
    if (k % 3 == 0) direction = ball.vertices[k % ball.vertices.size()] - origin;
    const double t_min = k % 2 ? 0 : unit(random);
    rays.add({origin, direction}, t_min, k % 4 ? infinity : t_min + 2 * unit(random));
  }
  return rays;
}

std::optional<PreliminaryHit> to_preliminary(const std::optional<Hit>& hit) {
  if (!hit) return std::nullopt;
  return PreliminaryHit{hit->t, hit->object, hit->triangle};
}

// occluded is exactly "first_hit from t_min exists and is no further than t_max",
// also with t_max at the first hit's t (inclusive) and just before it: on the mixed
// scene and on one whose tree is big enough for interleaved walks (more than 2 MiB),
// under the generic kernel (every lane alone) and AVX2 (four lanes side by side).
TEST(Occluded, IsFirstHitWithinRange) {
  // Small, big, and big with float corners.
  for (const int form : {0, 1, 2}) {
    const bool big = form > 0, float_corners = form == 2;
    Scene scene = float_corners ? float_mixed_scene() : mixed_scene();
    if (big) {
      const Mesh ball = make_icosphere({0.1, -0.2, 0.1}, 0.9, 6);
      scene.objects.push_back(float_corners ? testing::with_float_corners(ball) : ball);
    }
    const SceneBvh bvh = build_scene_bvh(scene);
    ASSERT_EQ(bvh_memory_bytes(bvh) > (std::size_t{2} << 20), big);
    ASSERT_EQ(bvh.float_packets.empty(), !float_corners);
    RayArrays rays = mixed_rays(scene, 6000, 4);
    // Copies of the first 2000 rays whose t_max is their first hit's t, and just below it.
    for (std::size_t k = 0; k < 2000; ++k) {
      const Ray ray{{rays.origins[3 * k], rays.origins[3 * k + 1], rays.origins[3 * k + 2]},
                    {rays.directions[3 * k], rays.directions[3 * k + 1], rays.directions[3 * k + 2]}};
      const auto hit = big ? intersect_scene_bvh(bvh, ray, rays.t_min[k]) : to_preliminary(first_hit(scene, ray, rays.t_min[k]));
      if (hit) {
        rays.add(ray, rays.t_min[k], hit->t);
        rays.add(ray, rays.t_min[k], std::nextafter(hit->t, -infinity));
      }
    }
    rays.add({{1e30, 0, 0}, {-1, 0.1, 0.2}}, 0, infinity);  // too far for the float walk
    rays.add({{0.1, 0.1, 2}, {0, 0, -1e-200}}, 0, infinity);  // a direction too short for it
    rays.add({{0.1, 0.1, 2}, {0, 0, -1}}, 2, 1);               // an empty range
    const RayBatch batch = rays.batch();
    // The truth: first_hit's exhaustive loop (on the big scene the BVH's first hit,
    // which the Bvh tests hold to that loop bit for bit, with a sample of the loop itself).
    std::vector<std::uint8_t> expected(batch.count);
    tbb::parallel_for(std::size_t{0}, batch.count, [&](std::size_t k) {
      const Ray ray = batch.ray(k);
      const auto hit = big ? intersect_scene_bvh(bvh, ray, batch.min_t(k)) : std::nullopt;
      const auto exact = !big || k % 50 == 0 ? first_hit(scene, ray, batch.min_t(k)) : std::nullopt;
      if (big && k % 50 == 0) {
        EXPECT_EQ(hit.has_value(), exact.has_value()) << "ray " << k;
        if (hit && exact) {
          EXPECT_EQ(hit->t, exact->t) << "ray " << k;
        }
      }
      expected[k] = big ? hit && hit->t <= batch.max_t(k) : exact && exact->t <= batch.max_t(k);
    });
    int hits = 0;
    for (const std::uint8_t e : expected) hits += e;
    EXPECT_GT(hits, 2000);
    EXPECT_LT(hits, static_cast<int>(batch.count) - 2000);
    for (const auto kernel : {detail::TraversalKernel::generic, detail::TraversalKernel::avx2}) {
      if (!detail::traversal_kernel_available(kernel)) continue;
      detail::limit_traversal_kernel(kernel);
      std::vector<std::uint8_t> out(batch.count, 7);
      occluded(bvh, batch, out.data());
      int wrong = 0;
      for (std::size_t k = 0; k < batch.count; ++k) wrong += out[k] != expected[k];
      EXPECT_EQ(wrong, 0) << "of " << batch.count << (big ? ", big tree" : "") << (float_corners ? ", float corners" : "")
                          << ", kernel " << static_cast<int>(kernel);
    }
    detail::limit_traversal_kernel(detail::TraversalKernel::avx512);
  }
}

// The batch count and list are the single-ray crossings, ray by ray, and agree with each other.
TEST(CountIntersections, BatchesAgreeWithSingleRays) {
  const Scene scene = mixed_scene();
  const SceneBvh bvh = build_scene_bvh(scene);
  const RayArrays rays = mixed_rays(scene, 10000, 9);  // more than two chunks
  const RayBatch batch = rays.batch();
  std::vector<std::int32_t> counts(batch.count, -1);
  count_intersections(bvh, batch, counts.data());
  const IntersectionList list = list_intersections(bvh, batch);
  ASSERT_EQ(list.offsets.size(), batch.count + 1);
  ASSERT_EQ(list.offsets[0], 0);
  ASSERT_EQ(static_cast<std::size_t>(list.offsets.back()), list.t.size());
  ASSERT_EQ(list.object.size(), list.t.size());
  ASSERT_EQ(list.primitive.size(), list.t.size());
  int wrong = 0;
  for (std::size_t k = 0; k < batch.count; ++k) {
    const std::vector<Crossing> expected = list_crossings(scene, batch.ray(k), batch.min_t(k), batch.max_t(k));
    bool same = counts[k] == static_cast<int>(expected.size()) &&
                list.offsets[k + 1] - list.offsets[k] == static_cast<std::int64_t>(expected.size());
    for (std::size_t c = 0; same && c < expected.size(); ++c) {
      const auto at = static_cast<std::size_t>(list.offsets[k]) + c;
      same = std::bit_cast<std::uint64_t>(list.t[at]) == std::bit_cast<std::uint64_t>(expected[c].t) &&
             list.object[at] == expected[c].object && list.primitive[at] == expected[c].triangle;
    }
    wrong += !same;
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(list.t.size(), 3000u);
}

// A broadcast origin and t range (stride 0) read one value for every ray.
TEST(CountIntersections, BroadcastsStrideZero) {
  const Scene scene = mixed_scene();
  const SceneBvh bvh = build_scene_bvh(scene);
  const RayArrays rays = mixed_rays(scene, 500, 2);
  const double origin[3] = {0.1, 0.2, 2.5}, t_min = 0.5, t_max = 10;
  RayBatch batch = rays.batch();
  batch.origins = origin;
  batch.origin_stride = 0;
  batch.t_min = &t_min;
  batch.t_min_stride = 0;
  batch.t_max = &t_max;
  batch.t_max_stride = 0;
  std::vector<std::int32_t> counts(batch.count);
  count_intersections(bvh, batch, counts.data());
  int wrong = 0;
  for (std::size_t k = 0; k < batch.count; ++k) {
    const Ray ray{{0.1, 0.2, 2.5}, {rays.directions[3 * k], rays.directions[3 * k + 1], rays.directions[3 * k + 2]}};
    wrong += counts[k] != count_crossings(scene, ray, 0.5, 10);
  }
  EXPECT_EQ(wrong, 0);
}

TEST(IsClosed, ClosedMeshesAndBrokenOnes) {
  for (const testing::ClosedShape& shape : testing::closed_shapes()) EXPECT_TRUE(is_closed(shape.mesh)) << shape.name;
  EXPECT_TRUE(is_closed(Mesh{}));
  const Mesh ball = make_icosphere({0, 0, 0}, 1, 1);
  Mesh holed = ball;
  holed.triangles.pop_back();
  EXPECT_FALSE(is_closed(holed));
  Mesh flipped = ball;
  std::swap(flipped.triangles[5][0], flipped.triangles[5][1]);
  EXPECT_FALSE(is_closed(flipped));
  Mesh doubled = ball;  // a second copy of every face: four triangles per edge
  doubled.triangles.insert(doubled.triangles.end(), ball.triangles.begin(), ball.triangles.end());
  EXPECT_FALSE(is_closed(doubled));
  Mesh degenerate = ball;
  degenerate.triangles.push_back({0, 0, 1});
  EXPECT_FALSE(is_closed(degenerate));
  Mesh out_of_range = ball;
  out_of_range.triangles[0][2] = static_cast<std::int32_t>(ball.vertices.size());
  EXPECT_FALSE(is_closed(out_of_range));
  // By index: the same surface with one vertex duplicated (same position, new index) is not closed.
  Mesh split = ball;
  split.vertices.push_back(split.vertices[split.triangles[0][0]]);
  split.triangles[0][0] = static_cast<std::int32_t>(split.vertices.size() - 1);
  EXPECT_FALSE(is_closed(split));
  EXPECT_FALSE(is_closed(make_height_field(4, 1)));  // open
}

TEST(Contains, RefusesWhatIsNotAClosedMesh) {
  Scene scene;
  scene.objects.push_back(Sphere{{0, 0, 0}, 1});
  scene.objects.push_back(make_height_field(4, 1));
  scene.objects.push_back(make_icosphere({0, 0, 0}, 1, 1));
  const SceneBvh bvh = build_scene_bvh(scene);
  const double point[3] = {0, 0, 0};
  std::uint8_t out = 7;
  const auto message = [&](int object) {
    try {
      contains(scene, bvh, point, 1, object, &out);
    } catch (const std::invalid_argument& error) {
      return std::string(error.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message(0), "contains: object 0: is a sphere, not a mesh");
  EXPECT_EQ(message(1),
            "contains: object 1: mesh is not closed (every edge must be shared by exactly two triangles of opposite "
            "orientation, vertices matched by position)");
  EXPECT_EQ(message(3), "contains: object 3: no such object (the scene has 3)");
  EXPECT_EQ(message(-1), "contains: object -1: no such object (the scene has 3)");
  EXPECT_EQ(out, 7);  // nothing written
  contains(scene, bvh, point, 1, 2, &out);
  EXPECT_EQ(out, 1);
}

// An STL-style mesh (every corner its own vertex, as the STL reader gives it) is closed
// once matched by position, and contains answers for it as for the welded mesh.
TEST(Contains, AcceptsAMeshWhoseCornersAreNotShared) {
  const Mesh welded = make_icosphere({0.1, 0, 0}, 1, 2);
  Mesh unshared;
  for (const auto& corners : welded.triangles) {
    const auto first = static_cast<std::int32_t>(unshared.vertices.size());
    for (const std::int32_t index : corners) unshared.vertices.push_back(welded.vertices[index]);
    unshared.triangles.push_back({first, first + 1, first + 2});
  }
  ASSERT_FALSE(is_closed(unshared));
  Scene scene;
  scene.objects = {welded, unshared};
  const SceneBvh bvh = build_scene_bvh(scene);
  const double points[6] = {0.05, 0.2, -0.1, 1.5, 0, 0};
  std::uint8_t from_welded[2], from_unshared[2];
  contains(scene, bvh, points, 2, 0, from_welded);
  contains(scene, bvh, points, 2, 1, from_unshared);
  EXPECT_EQ(from_welded[0], 1);
  EXPECT_EQ(from_welded[1], 0);
  EXPECT_EQ(from_unshared[0], from_welded[0]);
  EXPECT_EQ(from_unshared[1], from_welded[1]);
}

// Points within 1e-7 (relative) of a convex polyhedron's faces, edges and vertices,
// on both sides: contains against the exact answer of the polyhedron's plane test.
TEST(Contains, NearSurfacePointsOfAConvexPolyhedron) {
  std::mt19937_64 random(17);
  std::uniform_real_distribution<double> unit(0, 1);
  // A tilted, shifted icosphere (its faces are those of a convex polyhedron), other
  // objects beside it, whose crossings contains must ignore.
  const Eigen::Matrix3d tilt = Eigen::AngleAxisd(0.4, Vector3d(3, -1, 2).normalized()).toRotationMatrix();
  Mesh ball = make_icosphere({0, 0, 0}, 1, 2);
  for (Vector3d& v : ball.vertices) v = tilt * v * 3 + Vector3d(10, -20, 5);
  Scene scene;
  scene.objects.push_back(Sphere{{10, -20, 5}, 1});
  scene.objects.push_back(ball);
  scene.objects.push_back(Plane{{0, 0, 0}, {0, 0, 1}});
  const SceneBvh bvh = build_scene_bvh(scene);

  // Outward normals; every vertex is on or inside every face's plane (convexity).
  std::vector<Vector3d> normals;
  for (const auto& f : ball.triangles)
    normals.push_back((ball.vertices[f[1]] - ball.vertices[f[0]]).cross(ball.vertices[f[2]] - ball.vertices[f[0]]).normalized());
  for (std::size_t f = 0; f < normals.size(); ++f)
    for (const Vector3d& v : ball.vertices)
      ASSERT_LE(normals[f].dot(v - ball.vertices[ball.triangles[f][0]]), 1e-12);

  const double offset = 1e-7 * 23;  // relative to the coordinates' size (about 23)
  std::vector<double> points;
  std::vector<int> truth;
  int ambiguous = 0;
  while (truth.size() < 100000) {
    const std::size_t f = static_cast<std::size_t>(unit(random) * ball.triangles.size()) % ball.triangles.size();
    const auto& face = ball.triangles[f];
    // On the face, on one of its edges, or at one of its vertices.
    double w[3] = {unit(random), unit(random), unit(random)};
    const int kind = static_cast<int>(truth.size() % 3);
    if (kind >= 1) w[truth.size() % 2] = 0;
    if (kind == 2) w[(truth.size() / 2) % 3 == 0 ? 2 : 1 - truth.size() % 2] = 0;
    const double sum = w[0] + w[1] + w[2];
    if (sum == 0) continue;
    Vector3d p = Vector3d::Zero();
    for (int k = 0; k < 3; ++k) p += (w[k] / sum) * ball.vertices[face[k]];
    const double side = unit(random) < 0.5 ? -1 : 1;
    p += side * offset * normals[f];
    // The plane test: inside when below every face's plane; its margin must be far above rounding.
    double worst = -infinity;
    for (std::size_t g = 0; g < normals.size(); ++g)
      worst = std::max(worst, normals[g].dot(p - ball.vertices[ball.triangles[g][0]]));
    if (std::abs(worst) < 1e-12) {
      ++ambiguous;
      continue;
    }
    points.insert(points.end(), {p.x(), p.y(), p.z()});
    truth.push_back(worst < 0);
  }
  EXPECT_LT(ambiguous, 10);
  std::vector<std::uint8_t> inside(truth.size(), 7);
  contains(scene, bvh, points.data(), truth.size(), 1, inside.data());
  int wrong = 0, count_inside = 0;
  for (std::size_t k = 0; k < truth.size(); ++k) wrong += inside[k] != truth[k], count_inside += truth[k];
  EXPECT_EQ(wrong, 0) << "of " << truth.size();
  EXPECT_GT(count_inside, 40000);
  EXPECT_LT(count_inside, 60000);
}

// Points inside and outside the concave closed shapes.
TEST(Contains, KnownPointsOfClosedShapes) {
  for (const testing::ClosedShape& shape : testing::closed_shapes()) {
    Scene scene;
    scene.objects.push_back(shape.mesh);
    const SceneBvh bvh = build_scene_bvh(scene);
    for (const bool inside : {true, false}) {
      const std::vector<Vector3d>& points = inside ? shape.inside : shape.outside;
      std::vector<std::uint8_t> out(points.size(), 7);
      contains(scene, bvh, points[0].data(), points.size(), 0, out.data());
      for (std::size_t k = 0; k < points.size(); ++k)
        EXPECT_EQ(out[k], inside ? 1 : 0) << shape.name << " at " << points[k].transpose();
    }
  }
}

// Every batch query gives the same bits on one thread as on several.
TEST(RayQueries, ResultsDoNotDependOnTheThreadCount) {
  const Scene scene = mixed_scene();
  const SceneBvh bvh = build_scene_bvh(scene);
  const RayArrays rays = mixed_rays(scene, 30000, 13);
  const RayBatch batch = rays.batch();
  struct Results {
    std::vector<std::uint8_t> occluded, inside;
    std::vector<std::int32_t> counts;
    IntersectionList list;
  };
  const auto run = [&](int threads) {
    Results r;
    r.occluded.resize(batch.count);
    r.counts.resize(batch.count);
    r.inside.resize(batch.count);
    tbb::task_arena arena(threads);
    arena.execute([&] {
      occluded(bvh, batch, r.occluded.data());
      count_intersections(bvh, batch, r.counts.data());
      r.list = list_intersections(bvh, batch);
      contains(scene, bvh, rays.origins.data(), batch.count, 4, r.inside.data());
    });
    return r;
  };
  // More threads than cores, so that the arenas of 3 and 8 really get them.
  tbb::global_control allow(tbb::global_control::max_allowed_parallelism, 8);
  const Results one = run(1);
  for (const int threads : {2, 3, 8}) {
    const Results many = run(threads);
    EXPECT_EQ(many.occluded, one.occluded) << threads;
    EXPECT_EQ(many.counts, one.counts) << threads;
    EXPECT_EQ(many.inside, one.inside) << threads;
    EXPECT_EQ(many.list.offsets, one.list.offsets) << threads;
    EXPECT_EQ(many.list.object, one.list.object) << threads;
    EXPECT_EQ(many.list.primitive, one.list.primitive) << threads;
    ASSERT_EQ(many.list.t.size(), one.list.t.size());
    EXPECT_EQ(std::memcmp(many.list.t.data(), one.list.t.data(), one.list.t.size() * sizeof(double)), 0) << threads;
  }
}

// A set flag stops each query with Cancelled; a flag set during a long query stops
// it within a second; afterwards the same queries run normally.
TEST(RayQueries, CancelStopsEveryQuery) {
  const Scene scene = mixed_scene();
  const SceneBvh bvh = build_scene_bvh(scene);
  const RayArrays rays = mixed_rays(scene, 3 * static_cast<int>(batch_grain), 6);
  const RayBatch batch = rays.batch();
  CancelFlag cancel{true};
  std::vector<std::uint8_t> bytes(batch.count, 7);
  std::vector<std::int32_t> counts(batch.count, -7);
  EXPECT_THROW(occluded(bvh, batch, bytes.data(), &cancel), Cancelled);
  EXPECT_THROW(count_intersections(bvh, batch, counts.data(), &cancel), Cancelled);
  EXPECT_THROW(list_intersections(bvh, batch, &cancel), Cancelled);
  EXPECT_THROW(contains(scene, bvh, rays.origins.data(), batch.count, 4, bytes.data(), &cancel), Cancelled);
  EXPECT_EQ(bytes, std::vector<std::uint8_t>(batch.count, 7));  // nothing was written
  EXPECT_EQ(counts, std::vector<std::int32_t>(batch.count, -7));

  // A long query (a million rays through a big mesh), cancelled from another thread.
  Scene big;
  big.objects.push_back(make_icosphere({0, 0, 0}, 1, 6));
  const SceneBvh big_bvh = build_scene_bvh(big);
  std::vector<double> directions;
  std::mt19937_64 random(1);
  std::normal_distribution<double> normal;
  const std::size_t count = 1000000;
  for (std::size_t k = 0; k < 3 * count; ++k) directions.push_back(normal(random));
  const double origin[3] = {0.1, 0.2, 0.3}, t_min = 0, t_max = infinity;
  const RayBatch long_batch{count, origin, 0, directions.data(), 3, &t_min, 0, &t_max, 0};
  std::vector<std::int32_t> long_counts(count, -7);
  CancelFlag stop{false};
  std::chrono::steady_clock::time_point stopped_at;
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    stopped_at = std::chrono::steady_clock::now();
    stop = true;
  });
  EXPECT_THROW(count_intersections(big_bvh, long_batch, long_counts.data(), &stop), Cancelled);
  const auto returned_at = std::chrono::steady_clock::now();
  stopper.join();
  EXPECT_LT(std::chrono::duration<double>(returned_at - stopped_at).count(), 1.0);
  // Whole rays only: each count is either untouched or the ray's own.
  int partial = 0;
  for (std::size_t k = 0; k < count; k += 997)
    if (long_counts[k] != -7 && long_counts[k] != 1) ++partial;
  EXPECT_EQ(partial, 0);
  EXPECT_GT(std::count(long_counts.begin(), long_counts.end(), -7), 0);  // it did stop early

  cancel = false;
  EXPECT_NO_THROW(count_intersections(bvh, batch, counts.data(), &cancel));
  for (std::size_t k = 0; k < batch.count; ++k)
    ASSERT_EQ(counts[k], count_crossings(scene, batch.ray(k), batch.min_t(k), batch.max_t(k)));
}

// check_ray_batch's verdict comes from a branch-free pass per range of rays (a flat one
// when the directions lie end to end), then a ray-by-ray pass over a failing range: every
// kind of bad value, in the first, a middle and the last range, in every layout (own
// origins, one shared origin, Open3D's rows of six; one t range or one per ray), is
// found and named with its ray (the first bad ray, when a later one is bad too), and a
// batch without one passes. cast_rays, which checks each range (or band of an image's
// rows) as it traces it, rejects the same rays with the same errors.
TEST(CheckRayBatch, FindsEveryBadRayInEveryLayout) {
  const std::size_t count = 3 * batch_grain + 17;  // = 107 x 115: also an image 107 rays wide
  const std::size_t image_width = 107;
  Scene scene;
  scene.objects.push_back(Sphere{{0, 0, 3}, 1});
  const SceneBvh bvh = build_scene_bvh(scene);
  std::vector<double> t(count), uv(2 * count), normal(3 * count);
  std::vector<std::int32_t> object(count), primitive(count);
  const HitArrays out{t.data(), object.data(), primitive.data(), uv.data(), normal.data()};
  // The checking calls: check_ray_batch, cast_rays on a flat batch and on an image's rays.
  const auto check_with = [&](RayBatch batch, int call) {
    if (call == 0) return check_ray_batch(batch);
    batch.image_width = call == 2 ? image_width : 0;
    cast_rays(scene, bvh, batch, out);
  };
  struct Layout {
    std::size_t origin_stride, direction_stride;
    bool own_t;
  };
  const Layout layouts[] = {{3, 3, true}, {3, 3, false}, {0, 3, false}, {0, 3, true}, {6, 6, true}, {6, 6, false}};
  struct Bad {
    const char* field;
    int axis;  // 0-2: origin or direction component; 3: t_min; 4: t_max
    double value;
    const char* message;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Bad bads[] = {{"origins", 1, nan, "origins: ray "},          {"origins", 2, -infinity, "origins: ray "},
                      {"origins", 0, 2e60, "origins: ray "},         {"directions", 0, nan, "directions: ray "},
                      {"directions", 2, infinity, "directions: ray "}, {"directions", 1, -1e61, "directions: ray "},
                      {"zero", 0, 0, "is the zero vector"},           {"t", 3, nan, "t_min: ray "},
                      {"t", 4, nan, "t_max: ray "},                   {"t", 3, 5, "exceeds t_max"},
                      {"directions", 1, std::nextafter(max_coordinate, infinity), "directions: ray "},
                      {"origins", 0, -std::nextafter(max_coordinate, infinity), "origins: ray "}};
  for (const Layout& layout : layouts) {
    const std::size_t shared_origins = layout.origin_stride == 0;
    for (const std::size_t at : {std::size_t{0}, batch_grain + 5, count - 1}) {
      for (const Bad& bad : bads) {
        if (bad.field == std::string("origins") && shared_origins && at != 0) continue;  // one origin: ray 0's
        if (bad.axis >= 3 && !layout.own_t && at != 0) continue;                        // one t range: ray 0's
        // Rows of six hold the origin, then the direction (Open3D's layout).
        std::vector<double> rows(count * std::max<std::size_t>(layout.direction_stride, 3));
        std::vector<double> own_origins(3 * count);
        for (std::size_t k = 0; k < count; ++k)
          for (int a = 0; a < 3; ++a) {
            const double direction = a == 0 ? 1.0 + 1e-3 * static_cast<double>(k) : -0.5 * a;
            if (layout.direction_stride == 6) {
              rows[6 * k + a] = 0.25 * a;
              rows[6 * k + 3 + a] = direction;
            } else {
              rows[3 * k + a] = direction;
              own_origins[3 * k + a] = 0.25 * a;
            }
          }
        // The largest usable magnitudes and a negative zero, on a ray of every range.
        for (std::size_t k = 7; k < count; k += batch_grain) {
          double* row = rows.data() + k * (layout.direction_stride == 6 ? 6 : 3);
          double* direction = layout.direction_stride == 6 ? row + 3 : row;
          direction[1] = -max_coordinate, direction[2] = -0.0;
          (layout.direction_stride == 6 ? row : own_origins.data() + 3 * k)[0] = max_coordinate;
        }
        std::vector<double> t_min(layout.own_t ? count : 1, 0.0), t_max(layout.own_t ? count : 1, 1.0);
        double shared_origin[3] = {0, 0.25, 0.5};
        RayBatch batch;
        batch.count = count;
        batch.direction_stride = layout.direction_stride;
        batch.directions = layout.direction_stride == 6 ? rows.data() + 3 : rows.data();
        batch.origin_stride = layout.origin_stride;
        batch.origins = layout.origin_stride == 6 ? rows.data() : shared_origins ? shared_origin : own_origins.data();
        batch.t_min = t_min.data(), batch.t_max = t_max.data();
        batch.t_min_stride = batch.t_max_stride = layout.own_t ? 1 : 0;
        for (int call = 0; call < 3; ++call) EXPECT_NO_THROW(check_with(batch, call)) << call;
        double* origin = const_cast<double*>(batch.origins) + at * batch.origin_stride;
        double* direction = const_cast<double*>(batch.directions) + at * batch.direction_stride;
        const std::size_t t_at = layout.own_t ? at : 0;
        if (bad.field == std::string("origins")) origin[bad.axis] = bad.value;
        if (bad.field == std::string("directions")) direction[bad.axis] = bad.value;
        if (bad.field == std::string("zero")) direction[0] = direction[1] = direction[2] = 0;
        if (bad.axis == 3 && bad.field == std::string("t")) t_min[t_at] = bad.value;
        if (bad.axis == 4) t_max[t_at] = bad.value;
        // A second bad ray further on: the error still names the first.
        if (at != count - 1) const_cast<double*>(batch.directions)[(count - 1) * batch.direction_stride] = nan;
        const std::string where = "layout " + std::to_string(layout.origin_stride) + "/" +
                                  std::to_string(layout.direction_stride) + (layout.own_t ? " own t" : " one t") +
                                  ", ray " + std::to_string(at) + ", " + bad.field + " " + std::to_string(bad.value);
        for (int call = 0; call < 3; ++call) {
          try {
            check_with(batch, call);
            ADD_FAILURE() << where << ", call " << call << ": accepted";
          } catch (const std::invalid_argument& error) {
            const std::string message = error.what();
            EXPECT_NE(message.find(bad.message), std::string::npos) << where << ", call " << call << ": " << message;
            EXPECT_NE(message.find("ray " + std::to_string(at) + " "), std::string::npos)
                << where << ", call " << call << ": " << message;
          }
        }
      }
    }
  }
}

// Many points in a big tree: contains walks them in Morton order, block by block (more
// than one block here), and writes each answer to its own point. Against the truth of
// a unit icosphere (every face within 1e-3 of the unit sphere, inside it): points
// nearer the centre than 0.999 are inside, points beyond 1 outside.
TEST(Contains, ManyPointsOfABigTreeEachGetTheirOwnAnswer) {
  Scene scene;
  scene.objects.push_back(make_icosphere({0, 0, 0}, 1, 6));
  const SceneBvh bvh = build_scene_bvh(scene);
  ASSERT_GT(bvh_memory_bytes(bvh), std::size_t{2} << 20);  // big enough to be ordered
  const std::size_t count = (std::size_t{1} << 20) + 5000;
  std::mt19937_64 random(23);
  std::uniform_real_distribution<double> sym(-1, 1), unit(0, 1);
  std::vector<double> points(3 * count);
  std::vector<std::uint8_t> expected(count);
  for (std::size_t k = 0; k < count; ++k) {
    Vector3d direction(sym(random), sym(random), sym(random));
    while (direction.norm() < 1e-3) direction = Vector3d(sym(random), sym(random), sym(random));
    expected[k] = unit(random) < 0.5;
    const double radius = expected[k] ? 0.999 * unit(random) : 1.0001 + 0.5 * unit(random);
    const Vector3d point = radius * direction.normalized();
    for (int axis = 0; axis < 3; ++axis) points[3 * k + axis] = point[axis];
  }
  // Non-finite points (the Python layer refuses them; the C++ call takes them) are
  // ordered somewhere and crossed by nothing.
  points[3 * 1000] = std::numeric_limits<double>::quiet_NaN(), expected[1000] = 0;
  points[3 * 2000 + 1] = infinity, expected[2000] = 0;
  std::vector<std::uint8_t> out(count, 7);
  contains(scene, bvh, points.data(), count, 0, out.data());
  std::size_t wrong = 0;
  for (std::size_t k = 0; k < count; ++k) wrong += out[k] != expected[k];
  EXPECT_EQ(wrong, 0u);
}

}  // namespace
}  // namespace raycast
