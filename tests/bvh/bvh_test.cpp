// The fast path against the exact path, ray by ray: the BVH must return the same
// object, triangle, t (bit for bit) and normal as first_hit, for every ray.

#include <gtest/gtest.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iostream>
#include <iterator>
#include <limits>
#include <random>
#include <variant>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "bvh/bvh_build_parts.h"
#include "bvh/bvh_leaf.h"
#include "bvh/bvh_traverse_kernel.h"
#include "raycast/bvh.h"
#include "raycast/first_hit.h"
#include "raycast/mesh_gen.h"
#include "raycast/render.h"
#include "raycast/scene_io.h"
#include "support/test_support.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

// A hit as the failure messages show it.
std::string describe(const std::optional<Hit>& hit) {
  if (!hit) return std::string("miss");
  return std::to_string(hit->object) + "/" + std::to_string(hit->triangle) + " t=" + std::to_string(hit->t);
}

using testing::same_hit;

// Compares the fast path, one ray at a time and in bundles of four consecutive
// rays (normals from the scene), and through first_hits_bvh in runs of 16, 4 and 1,
// with the exact path on every ray (on every reference_stride()-th ray, and the fast
// paths with each other on the rest); returns the number of rays that hit something.
// The paths run in parallel over the rays; the comparison is serial.
int expect_same_hits(const Scene& scene, const SceneBvh& bvh, const std::vector<Ray>& rays,
                     double min_t, const std::string& what) {
  const std::size_t stride = testing::reference_stride();
  std::vector<std::optional<Hit>> expected(rays.size()), actual(rays.size()), bundled(rays.size()),
      completed(rays.size());
  tbb::parallel_for(std::size_t{0}, rays.size(), [&](std::size_t k) {
    if (k % stride == 0) expected[k] = first_hit(scene, rays[k], min_t);
    if (const auto fast = intersect_scene_bvh(bvh, rays[k], min_t)) actual[k] = complete_hit(scene, rays[k], *fast);
  });
  tbb::parallel_for(std::size_t{0}, rays.size() / 4, [&](std::size_t group) {
    const std::array<Ray, 4> four{rays[4 * group], rays[4 * group + 1], rays[4 * group + 2], rays[4 * group + 3]};
    const auto found = intersect_scene_bvh4(bvh, four, min_t);
    for (int r = 0; r < 4; ++r)
      if (found[r]) bundled[4 * group + r] = complete_hit(scene, four[r], *found[r]);
  });
  for (std::size_t k = rays.size() / 4 * 4; k < rays.size(); ++k) bundled[k] = actual[k];
  // The batch form (walks interleaved on trees bigger than 2 MiB), in chunks of
  // uneven sizes, with min_t per ray.
  std::vector<std::optional<Hit>> batched(rays.size());
  {
    std::vector<std::optional<PreliminaryHit>> found(rays.size());
    const std::vector<double> min_ts(rays.size(), min_t);
    constexpr std::size_t chunk = 37;
    tbb::parallel_for(std::size_t{0}, (rays.size() + chunk - 1) / chunk, [&](std::size_t c) {
      const std::size_t first = c * chunk, size = std::min(chunk, rays.size() - first);
      intersect_scene_bvh(bvh, std::span(rays).subspan(first, size), std::span(min_ts).subspan(first, size),
                          std::span(found).subspan(first, size));
      for (std::size_t k = first; k < first + size; ++k)
        if (found[k]) batched[k] = complete_hit(scene, rays[k], *found[k]);
    });
  }
  // first_hits_bvh on runs of 16, 4 and single rays (and lengths between), from the origin of the run's first ray.
  const std::size_t runs[] = {16, 16, 4, 16, 1, 8, 3, 20};
  for (std::size_t first = 0, run = 0; first < rays.size(); first += runs[run % std::size(runs)], ++run) {
    const std::size_t size = std::min(runs[run % std::size(runs)], rays.size() - first);
    first_hits_bvh(scene, bvh, make_bvh_origin(bvh, rays[first].origin), std::span(rays).subspan(first, size),
                   min_t, std::span(completed).subspan(first, size));
  }
  // The same searches without normals (the renderer's path), on other runs, each hit then
  // completed by hit_normal from its ref (no reuse between neighbours).
  std::vector<std::optional<Hit>> from_refs(rays.size());
  {
    std::vector<std::optional<PreliminaryHit>> found(rays.size());
    std::vector<BvhTriangleRef> refs(rays.size());
    const std::size_t other_runs[] = {4, 16, 7, 16, 2, 32};
    for (std::size_t first = 0, run = 0; first < rays.size(); first += other_runs[run % std::size(other_runs)], ++run) {
      const std::size_t size = std::min(other_runs[run % std::size(other_runs)], rays.size() - first);
      intersect_scene_bvh(bvh, make_bvh_origin(bvh, rays[first].origin), std::span(rays).subspan(first, size), min_t,
                          std::span(found).subspan(first, size), std::span(refs).subspan(first, size));
    }
    for (std::size_t k = 0; k < rays.size(); ++k)
      if (found[k])
        from_refs[k] = Hit{found[k]->object, found[k]->triangle, found[k]->t,
                           hit_normal(scene, bvh, rays[k], *found[k], refs[k])};
  }
  int hits = 0, failures = 0;
  for (std::size_t k = 0; k < rays.size() && failures < 5; ++k) {
    // Off the stride, the one-ray walk stands in for the reference (and is compared with it on it).
    if (k % stride != 0) expected[k] = actual[k];
    if (!same_hit(expected[k], from_refs[k])) {
      ++failures;
      ADD_FAILURE() << what << ": ray " << k << " through intersect_scene_bvh from its origin and hit_normal: exact "
                    << describe(expected[k]) << ", fast " << describe(from_refs[k]);
    }
    if (!same_hit(expected[k], bundled[k])) {
      ++failures;
      ADD_FAILURE() << what << ": ray " << k << " in a bundle of four: exact " << describe(expected[k])
                    << ", bundled " << describe(bundled[k]);
    }
    if (!same_hit(expected[k], batched[k])) {
      ++failures;
      ADD_FAILURE() << what << ": ray " << k << " through the batch form: exact " << describe(expected[k])
                    << ", batched " << describe(batched[k]);
    }
    if (!same_hit(expected[k], completed[k])) {
      ++failures;
      ADD_FAILURE() << what << ": ray " << k << " through first_hits_bvh: exact " << describe(expected[k])
                    << ", fast " << describe(completed[k]);
    }
    bool same = expected[k].has_value() == actual[k].has_value();
    if (same && expected[k]) {
      same = expected[k]->object == actual[k]->object && expected[k]->triangle == actual[k]->triangle &&
             bits(expected[k]->t) == bits(actual[k]->t);
      for (int axis = 0; axis < 3; ++axis)
        same = same && bits(expected[k]->normal[axis]) == bits(actual[k]->normal[axis]);
      ++hits;
    }
    if (!same) {
      ++failures;
      ADD_FAILURE() << what << ": ray " << k << " origin (" << rays[k].origin.transpose() << ") direction ("
                    << rays[k].direction.transpose() << ") min_t " << min_t << ": exact "
                    << describe(expected[k]) << ", fast " << describe(actual[k]);
    }
  }
  return hits;
}

int expect_same_hits(const Scene& scene, const std::vector<Ray>& rays, double min_t, const std::string& what) {
  return expect_same_hits(scene, build_scene_bvh(scene), rays, min_t, what);
}

// Every pixel's viewing ray (or every step-th pixel of every step-th row).
std::vector<Ray> viewing_rays(const Camera& camera, int width, int height, int step = 1) {
  std::vector<Ray> rays;
  for (int i = 0; i < height; i += step)
    for (int j = 0; j < width; j += step) rays.push_back(viewing_ray(camera, i, j, width, height));
  return rays;
}

Vector3d random_direction(std::mt19937_64& random) {
  std::normal_distribution<double> normal;
  Vector3d d(normal(random), normal(random), normal(random));
  // Now and then zero a component or two: axis-parallel rays are the slab test's edge case.
  std::uniform_int_distribution<int> pick(0, 9);
  const int choice = pick(random);
  if (choice == 0) d[0] = 0;
  if (choice == 1) d[1] = d[2] = 0;
  if (choice == 2) d = d.normalized() * 1e-9;  // tiny directions: large t
  if (d.squaredNorm() == 0) d = Vector3d(0, 0, 1);
  return d;
}

// Rays from points uniform in a box around the scene toward random directions, and
// rays aimed at random vertices of a mesh (the ones that hit, including at edges).
std::vector<Ray> random_rays(int count, const Vector3d& lower, const Vector3d& upper, const Mesh* aim,
                             std::uint64_t seed) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<Ray> rays;
  for (int k = 0; k < count; ++k) {
    Vector3d origin;
    for (int axis = 0; axis < 3; ++axis) origin[axis] = lower[axis] + (upper[axis] - lower[axis]) * unit(random);
    Vector3d direction = random_direction(random);
    if (aim && !aim->vertices.empty() && k % 2 == 1) {
      std::uniform_int_distribution<std::size_t> vertex(0, aim->vertices.size() - 1);
      direction = aim->vertices[vertex(random)] - origin;
      if (direction.squaredNorm() == 0) direction = Vector3d(1, 0, 0);
    }
    rays.push_back({origin, direction});
  }
  return rays;
}

Scene scene_of(std::vector<Object> objects) {
  Scene scene;
  scene.camera = make_camera({0, 0, 3}, {0, 0, -1}, {0, 1, 0}, 1, 1.6, 0.9);
  scene.objects = std::move(objects);
  return scene;
}

TEST(BvhLeaf, TriangleTestIsBitIdenticalToTheReference) {
  std::mt19937_64 random(7);
  std::uniform_real_distribution<double> coordinate(-1, 1);
  std::uniform_int_distribution<int> scale_exponent(-30, 30);
  int hits = 0;
  for (int k = 0; k < 200000; ++k) {
    const double scale = std::ldexp(1.0, scale_exponent(random) / 3);
    Vector3d corner[3];
    for (Vector3d& c : corner) c = scale * Vector3d(coordinate(random), coordinate(random), coordinate(random));
    if (k % 7 == 0) corner[2] = corner[0] + 1e-9 * (corner[1] - corner[0]);  // slivers
    const Ray ray{Vector3d(coordinate(random), coordinate(random), coordinate(random)) * 0.1 * scale,
                  random_direction(random)};
    const double min_t = k % 3 == 0 ? 0.0 : 1e-3;
    const auto expected = intersect_triangle(corner[0], corner[1], corner[2], ray, min_t);
    BvhPrimitive p{};
    for (int axis = 0; axis < 3; ++axis)
      p.a[axis] = corner[0][axis], p.b[axis] = corner[1][axis], p.c[axis] = corner[2][axis];
    const auto actual = detail::intersect_leaf_triangle(p, detail::make_triangle_ray(ray), min_t);
    ASSERT_EQ(expected.has_value(), actual.has_value()) << k;
    if (expected) {
      ASSERT_EQ(bits(*expected), bits(*actual)) << k;
      ++hits;
    }
  }
  EXPECT_GT(hits, 1000);
}

// The build's outward rounding of box bounds steps the bits where std::nextafter
// would be called: the same float for every double, signs, zeros, subnormals, the
// largest floats and values beyond them, exact floats and values between floats.
TEST(BvhBuild, OutwardRoundingIsTheNearestFloatOrItsNeighbour) {
  constexpr float infinity = std::numeric_limits<float>::infinity();
  const auto expected_down = [&](double x) {
    const float f = static_cast<float>(x);
    return static_cast<double>(f) > x ? std::nextafter(f, -infinity) : f;
  };
  const auto expected_up = [&](double x) {
    const float f = static_cast<float>(x);
    return static_cast<double>(f) < x ? std::nextafter(f, infinity) : f;
  };
  std::vector<double> values = {0.0, -0.0, 1.0, -1.0, 0x1p-149, -0x1p-149, 0x1p-150, -0x1p-150, 0x1p-126, -0x1p-126,
                                1e-300, -1e-300, 3.4028234663852886e38, -3.4028234663852886e38, 3.5e38, -3.5e38,
                                1e300, -1e300, 0.1, -0.1, std::numeric_limits<double>::infinity(),
                                -std::numeric_limits<double>::infinity()};
  std::mt19937_64 random(12);
  std::uniform_real_distribution<double> mantissa(-1, 1);
  std::uniform_int_distribution<int> exponent(-160, 130);
  for (int k = 0; k < 200000; ++k) {
    const double x = std::ldexp(mantissa(random), exponent(random));
    values.push_back(x);
    values.push_back(static_cast<double>(static_cast<float>(x)));  // exactly a float (or infinite)
  }
  for (const double x : values) {
    ASSERT_EQ(std::bit_cast<std::uint32_t>(detail::round_down(x)), std::bit_cast<std::uint32_t>(expected_down(x))) << x;
    ASSERT_EQ(std::bit_cast<std::uint32_t>(detail::round_up(x)), std::bit_cast<std::uint32_t>(expected_up(x))) << x;
  }
}

// The origin brackets against their definition with std::nextafter: the float below
// (above) the nearest float when that is below (above) the coordinate, else the float
// one further; signs, zeros, subnormals, exact floats and values between floats. The
// brackets must be strictly below and above.
// Whatever the collapse does with a leaf (here, on trees small enough, halves of leaves
// of two packets in free slots), every primitive of the scene is in exactly one leaf lane,
// and every leaf's box encloses its triangles' corners; and the build is the same each time.
TEST(BvhBuild, EveryPrimitiveInOneLeafWhoseBoxEnclosesIt) {
  for (const Mesh& mesh : {make_torus_knot(2, 3, 1, 0.3, 700, 16), make_random_soup(30000, 5)}) {
    const Scene scene = scene_of({mesh, Sphere{{0.2, 0.1, 0.3}, 0.25}});
    const SceneBvh bvh = build_scene_bvh(scene);
    ASSERT_FALSE(bvh.packets.empty());
    std::vector<int> seen(mesh.triangles.size() + 1, 0);  // the last: the sphere
    int one_packet_leaves = 0, two_packet_leaves = 0;
    for (const BvhNode& node : bvh.nodes)
      for (int slot = 0; slot < bvh_width; ++slot) {
        const std::uint32_t packets = node.count[slot] & ~leaf_has_spheres;
        if (packets == 0) continue;
        (packets == 1 ? one_packet_leaves : two_packet_leaves) += 1;
        for (std::uint32_t p = 0; p < packets; ++p) {
          const BvhPacket& packet = bvh.packets[static_cast<std::size_t>(node.child[slot]) + p];
          for (int lane = 0; lane < bvh_packet_width; ++lane) {
            if (packet.object[lane] < 0) continue;
            if (packet.object[lane] == 1) {
              ++seen.back();
              continue;
            }
            ++seen[static_cast<std::size_t>(packet.triangle[lane])];
            const float lower[3] = {node.lower_x[slot], node.lower_y[slot], node.lower_z[slot]};
            const float upper[3] = {node.upper_x[slot], node.upper_y[slot], node.upper_z[slot]};
            for (const auto* corner : {packet.a, packet.b, packet.c})
              for (int axis = 0; axis < 3; ++axis) {
                ASSERT_LE(lower[axis], corner[axis][lane]);
                ASSERT_GE(upper[axis], corner[axis][lane]);
              }
          }
        }
      }
    EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](int n) { return n == 1; }));
    EXPECT_GT(one_packet_leaves, two_packet_leaves);  // (most leaves of two packets were split)
    const SceneBvh again = build_scene_bvh(scene);
    ASSERT_EQ(again.nodes.size(), bvh.nodes.size());
    EXPECT_EQ(std::memcmp(again.nodes.data(), bvh.nodes.data(), bvh.nodes.size() * sizeof(BvhNode)), 0);
  }
}

TEST(BvhLeaf, OriginBracketsAreTheNeighbouringFloats) {
  const auto expected_below = [](double o) {
    const float nearest = static_cast<float>(o);
    const float one_down = std::nextafter(nearest, -std::numeric_limits<float>::infinity());
    return static_cast<double>(nearest) < o ? one_down : std::nextafter(one_down, -std::numeric_limits<float>::infinity());
  };
  const auto expected_above = [](double o) {
    const float nearest = static_cast<float>(o);
    const float one_up = std::nextafter(nearest, std::numeric_limits<float>::infinity());
    return static_cast<double>(nearest) > o ? one_up : std::nextafter(one_up, std::numeric_limits<float>::infinity());
  };
  std::vector<double> values = {0.0, -0.0, 1.0, -1.0, 0x1p-149, -0x1p-149, 0x1p-126, -0x1p-126, 0x1p-150, -0x1p-150,
                                1e-300, -1e-300, 3.0e38, -3.0e38, 0.1, -0.1};
  std::mt19937_64 random(11);
  std::uniform_real_distribution<double> mantissa(-1, 1);
  std::uniform_int_distribution<int> exponent(-160, 120);
  for (int k = 0; k < 200000; ++k) {
    const double x = std::ldexp(mantissa(random), exponent(random));
    values.push_back(x);
    values.push_back(static_cast<double>(static_cast<float>(x)));  // exactly a float
  }
  for (const double o : values) {
    float below[3], above[3];
    detail::make_origin_brackets(Vector3d(o, -o, o), below, above);
    // (Compared as values: where the bracket is zero its sign is immaterial to a slab bound.)
    ASSERT_EQ(below[0], expected_below(o)) << o;
    ASSERT_EQ(above[0], expected_above(o)) << o;
    ASSERT_EQ(below[1], expected_below(-o)) << o;
    ASSERT_EQ(above[1], expected_above(-o)) << o;
    ASSERT_LT(static_cast<double>(below[0]), o);
    ASSERT_GT(static_cast<double>(above[0]), o);
  }
}

// prepare_four_rays_avx2 sets up four rays with their own origins side by side (the
// soundness checks, the origins' float brackets, the box rays and the triangle rays);
// each ray must get exactly what the one-ray set-up gives it, field by field and bit
// for bit: origins on and off float values, of every sign and size (past the sound
// range too), directions with zero, negative-zero, tiny and huge components, min_t
// of every size; scenes with and without a sphere (which bounds sound origins further).
TEST(Bvh, FourRaySetUpIsTheOneRaySetUp) {
  if (!detail::traversal_kernel_available(detail::TraversalKernel::avx2)) GTEST_SKIP() << "no AVX2 on this CPU";
  std::mt19937_64 random(317);
  std::uniform_real_distribution<double> mantissa(-1, 1);
  std::uniform_int_distribution<int> exponent(-160, 26), pick(0, 15);
  const auto coordinate = [&](bool direction) {
    const double x = std::ldexp(mantissa(random), exponent(random));
    switch (pick(random)) {
      case 0: return static_cast<double>(static_cast<float>(x));  // exactly a float
      case 1: return direction ? 0.0 : static_cast<double>(static_cast<float>(x));
      case 2: return direction ? -0.0 : x;
      case 3: return direction ? std::ldexp(mantissa(random), -70) : std::ldexp(x, 40);  // below box_zero / unsound
      case 4: return direction ? std::ldexp(mantissa(random), 1010) : -x;                 // an unsound direction
      default: return direction ? mantissa(random) : std::ldexp(mantissa(random), 2);
    }
  };
  for (const bool with_sphere : {false, true}) {
    Scene scene;
    scene.objects.push_back(make_torus_knot(2, 3, 1, 0.25, 60, 8));
    if (with_sphere) scene.objects.push_back(Sphere{{0.5, 0.5, 0.5}, 1e-3});
    const SceneBvh bvh = build_scene_bvh(scene);
    ASSERT_TRUE(bvh.loose.empty());
    const detail::TreeBounds bounds = detail::tree_bounds(bvh);
    int set_up = 0, refused = 0, dropped = 0, kept_hits = 0;
    for (int group = 0; group < 200000; ++group) {
      Ray rays[4];
      double min_t[4];
      bool all_sound = true;
      for (int r = 0; r < 4; ++r) {
        rays[r].origin = Vector3d(coordinate(false), coordinate(false), coordinate(false));
        rays[r].direction = Vector3d(coordinate(true), coordinate(true), coordinate(true));
        const int kind = pick(random);
        min_t[r] = kind == 0 ? 0.0 : kind == 1 ? std::ldexp(mantissa(random), 1001) : std::abs(coordinate(false));
        const double largest = rays[r].direction.cwiseAbs().maxCoeff();
        all_sound = all_sound && detail::origin_is_sound(bvh, rays[r].origin) &&
                    detail::direction_is_sound(rays[r], min_t[r], largest);
      }
      detail::TriangleRay triangle_rays[4];
      detail::Search searches[4];
      detail::BoxRay box_rays[4];
      unsigned entering = 0;
      const bool prepared =
          detail::prepare_four_rays_avx2(bvh, bounds, rays, min_t, triangle_rays, searches, box_rays, entering);
      ASSERT_EQ(prepared, all_sound) << "group " << group;
      if (!prepared) {
        ++refused;
        continue;
      }
      ++set_up;
      for (int r = 0; r < 4; ++r) {
        float below[3], above[3];
        detail::make_origin_brackets(rays[r].origin, below, above);
        const int box_exponent = detail::box_exponent(rays[r].direction.cwiseAbs().maxCoeff());
        detail::BoxRay expected;
        detail::make_box_ray(rays[r], below, above, min_t[r], box_exponent, expected);
        const detail::BoxRay& actual = box_rays[r];
        const auto fbits = [](float x) { return std::bit_cast<std::uint32_t>(x); };
        for (int axis = 0; axis < 3; ++axis) {
          ASSERT_EQ(fbits(actual.origin_near[axis]), fbits(expected.origin_near[axis])) << group << " " << r << " " << axis;
          ASSERT_EQ(fbits(actual.origin_far[axis]), fbits(expected.origin_far[axis])) << group << " " << r << " " << axis;
          ASSERT_EQ(fbits(actual.inverse[axis]), fbits(expected.inverse[axis])) << group << " " << r << " " << axis;
          ASSERT_EQ(actual.near_offset[axis], expected.near_offset[axis]) << group << " " << r;
          ASSERT_EQ(actual.far_offset[axis], expected.far_offset[axis]) << group << " " << r;
        }
        ASSERT_EQ(fbits(actual.min_threshold), fbits(expected.min_threshold)) << group << " " << r << " " << min_t[r];
        const detail::TriangleRay triangle = detail::make_triangle_ray(rays[r]);
        const detail::TriangleRay& t = triangle_rays[r];
        ASSERT_EQ(std::memcmp(t.origin, triangle.origin, sizeof t.origin), 0);
        ASSERT_EQ(t.kx, triangle.kx);
        ASSERT_EQ(t.ky, triangle.ky);
        ASSERT_EQ(t.kz, triangle.kz);
        ASSERT_EQ(bits(t.shear_x), bits(triangle.shear_x));
        ASSERT_EQ(bits(t.shear_y), bits(triangle.shear_y));
        ASSERT_EQ(bits(t.shear_z), bits(triangle.shear_z));
        ASSERT_EQ(t.parallel, triangle.parallel);
        ASSERT_EQ(bits(searches[r].threshold_scale),
                  bits(detail::power_of_two(box_exponent) * (1 + 2 * detail::traversal_slack)));
        ASSERT_FALSE(searches[r].found);
        // A ray the set-up drops (it misses the tree's box) hits nothing: the one-ray walk
        // agrees, and on a sample the exact loop. (Of the rays it keeps, a sample too: to
        // show that rays that enter do hit.)
        if ((entering >> r & 1) == 0) {
          ++dropped;
          ASSERT_FALSE(intersect_scene_bvh(bvh, rays[r], min_t[r])) << "group " << group << " ray " << r;
          if (group % 16 == 0) {
            ASSERT_FALSE(first_hit(scene, rays[r], min_t[r])) << "group " << group << " ray " << r;
          }
        } else if (group % 16 == 0) {
          kept_hits += first_hit(scene, rays[r], min_t[r]).has_value();
        }
      }
    }
    // Both branches, many times; rays dropped and rays that enter and hit.
    EXPECT_GT(set_up, 1000);
    EXPECT_GT(refused, 1000);
    EXPECT_GT(dropped, 1000);
    EXPECT_GT(kept_hits, 100);
  }
}

// The closed box [low, high] as 12 triangles, outward.
Mesh box_mesh(const Vector3d& low, const Vector3d& high) {
  Mesh mesh;
  for (int k = 0; k < 8; ++k)
    mesh.vertices.emplace_back(k & 1 ? high.x() : low.x(), k & 2 ? high.y() : low.y(), k & 4 ? high.z() : low.z());
  mesh.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                    {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return mesh;
}

// The batch form drops, before any set-up, the rays of a plane-free scene that surely
// miss the tree's bounds (detail::four_may_meet_tree_avx2). Here the bounds are a box
// whose corners are floats, and the scene the closed box mesh on them, so that a ray
// meets the box at some t >= min_t exactly when the exact loop finds the mesh there
// (the tree's own bounds are a float step wider: they drop fewer). Rays aimed at its
// corners, edges and faces, exactly or nudged by 1e-15 to 1e-3, from outside and
// inside, with min_t before, at and beyond the target, and directions with zero, tiny
// and huge components: no ray the exact loop finds a hit for may be dropped, and every
// ray gets first_hit's answer through the batch form.
TEST(Bvh, BatchFormDropsOnlyRaysThatMissTheTree) {
  if (!detail::traversal_kernel_available(detail::TraversalKernel::avx2)) GTEST_SKIP() << "no AVX2 on this CPU";
  const Vector3d low(-1, -0.5, -0.25), high(1, 0.75, 0.875);
  const Scene scene = scene_of({box_mesh(low, high)});
  const SceneBvh bvh = build_scene_bvh(scene);
  const detail::TreeBounds tree = detail::tree_bounds(bvh);
  detail::TreeBounds bounds;
  for (int axis = 0; axis < 3; ++axis) {
    bounds.lower[axis] = static_cast<float>(low[axis]), bounds.upper[axis] = static_cast<float>(high[axis]);
    ASSERT_LE(tree.lower[axis], bounds.lower[axis]);
    ASSERT_GE(tree.upper[axis], bounds.upper[axis]);
  }
  std::mt19937_64 random(1729);
  std::uniform_real_distribution<double> unit(0, 1);
  const auto between = [&](double a, double b) { return a + (b - a) * unit(random); };
  const int count = 40000;
  std::vector<Ray> rays(count);
  std::vector<double> min_t(count);
  for (int k = 0; k < count; ++k) {
    // A target on the box: a corner, a point on an edge or on a face.
    Vector3d target;
    const int free_axes = k % 3;  // 0: a corner, 1: an edge, 2: a face
    const int first_free = static_cast<int>(random() % 3);
    for (int axis = 0; axis < 3; ++axis) {
      const bool free = free_axes > 0 && (axis == first_free || (free_axes == 2 && axis == (first_free + 1) % 3));
      target[axis] = free ? between(low[axis], high[axis]) : (random() % 2 ? high[axis] : low[axis]);
    }
    if (k % 4 != 0) target += Vector3d(between(-1, 1), between(-1, 1), between(-1, 1)) * std::pow(10.0, between(-15, -3));
    Vector3d origin;
    for (int axis = 0; axis < 3; ++axis)
      origin[axis] = k % 7 == 0 ? between(low[axis], high[axis]) : between(3 * low[axis] - 2 * high[axis], 3 * high[axis] - 2 * low[axis]);
    Vector3d direction = target - origin;
    switch (k % 11) {
      case 0: direction[static_cast<int>(random() % 3)] = 0; break;                // along a face's plane, or parallel to it
      case 1: direction[static_cast<int>(random() % 3)] = 0x1p-700; break;          // tiny: never dropped
      case 2: direction *= 0x1p520; break;                                           // huge: never dropped
      case 3: origin[static_cast<int>(random() % 3)] = random() % 2 ? low[0] : high[2]; break;  // on a bound's plane
      default: break;
    }
    rays[k] = Ray{origin, direction};
    const double choices[] = {0.0, 1.0, 1.0 - 1e-12, 1.0 + 1e-12, 0.5, 2.0};
    min_t[k] = choices[random() % std::size(choices)];
  }
  std::vector<std::optional<PreliminaryHit>> found(count);
  intersect_scene_bvh(bvh, rays, min_t, found);
  int dropped = 0, kept = 0, kept_hits = 0, failures = 0;
  for (int k = 0; k + 4 <= count && failures < 5; k += 4) {
    const unsigned meeting = detail::four_may_meet_tree_avx2(bounds, &rays[k], &min_t[k]);
    const unsigned meeting_tree = detail::four_may_meet_tree_avx2(tree, &rays[k], &min_t[k]);
    for (int r = 0; r < 4; ++r) {
      const std::optional<Hit> expected = first_hit(scene, rays[k + r], min_t[k + r]);
      const bool kept_ray = (meeting >> r & 1) != 0 && (meeting_tree >> r & 1) != 0;
      dropped += !kept_ray;
      kept += kept_ray;
      kept_hits += kept_ray && expected.has_value();
      const auto& actual = found[k + r];
      const bool same = expected.has_value() == actual.has_value() &&
                        (!expected || (expected->triangle == actual->triangle && bits(expected->t) == bits(actual->t)));
      if ((!kept_ray && expected) || !same) {
        ++failures;
        ADD_FAILURE() << "ray " << k + r << " from (" << rays[k + r].origin.transpose() << ") direction ("
                      << rays[k + r].direction.transpose() << ") min_t " << min_t[k + r]
                      << (kept_ray ? " kept" : " dropped") << ": exact " << describe(expected);
      }
    }
  }
  // Both verdicts, many times, and hits among the kept rays.
  EXPECT_GT(dropped, count / 10);
  EXPECT_GT(kept, count / 10);
  EXPECT_GT(kept_hits, count / 20);
}

// Sixteen-ray bundles from one eye that surely miss the whole tree take only the planes
// (detail::bundle_misses_tree). The tree is a closed box mesh (a ray that enters the
// tree's box hits it) with a sphere inside; a plane lies beside it. Eyes all around the
// box and inside it, bundles aimed at its corners and edges at spreads from 1e-9 to 0.5,
// so that many straddle its outline, in every octant, min_t 0, 1 or beyond the box: every
// ray must get first_hit's answer bit for bit, and every culled bundle must have no hit in
// the tree (first_hit on the scene without its plane).
TEST(Bvh, BundlesThatMissTheTreeGetOnlyThePlanes) {
  const Vector3d low(-1, -0.5, -0.3), high(1, 0.7, 0.9);
  Scene scene = scene_of({box_mesh(low, high), Sphere{{0.2, 0.1, 0.3}, 0.25}, Plane{{0, 0, -2}, {0.1, 0.2, 1}}});
  Scene tree_only = scene;
  tree_only.objects.pop_back();
  const SceneBvh bvh = build_scene_bvh(scene);
  std::mt19937_64 random(2026);
  std::uniform_real_distribution<double> unit(0, 1);
  const auto between = [&](double a, double b) { return a + (b - a) * unit(random); };
  const auto random_unit = [&] {
    Vector3d v;
    do v = Vector3d(between(-1, 1), between(-1, 1), between(-1, 1));
    while (v.norm() < 0.1 || v.norm() > 1);
    return v.normalized();
  };
  int culled = 0, kept_without_tree_hits = 0, with_tree_hits = 0, failures = 0;
  for (int bundle = 0; bundle < 20000 && failures < 5; ++bundle) {
    // The eye: outside the box (up to 3 box sizes away) or, one bundle in five, inside.
    Vector3d eye;
    const bool inside = bundle % 5 == 0;
    do
      for (int axis = 0; axis < 3; ++axis)
        eye[axis] = inside ? between(low[axis], high[axis]) : between(3 * low[axis] - 2 * high[axis], 3 * high[axis] - 2 * low[axis]);
    while (!inside && (eye.array() > low.array()).all() && (eye.array() < high.array()).all());
    // The target: a corner, or a point on an edge, nudged off it.
    Vector3d target;
    const int free_axis = static_cast<int>(random() % 4);  // 3: a corner
    for (int axis = 0; axis < 3; ++axis)
      target[axis] = axis == free_axis ? between(low[axis], high[axis]) : (random() % 2 ? high[axis] : low[axis]);
    target += std::pow(10.0, between(-9, -1)) * random_unit();
    const Vector3d aim = target - eye;
    const double spread = aim.norm() * std::pow(10.0, between(-9, std::log10(0.5)));
    const Vector3d across = random_unit().cross(aim).normalized(), up = aim.cross(across).normalized();
    const double min_t = bundle % 3 == 0 ? 0.0 : bundle % 3 == 1 ? 1.0 : between(0.5, 4);
    std::vector<Ray> rays;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) rays.push_back(Ray{eye, aim + spread * ((i - 1.5) * up + (j - 1.5) * across)});
    std::vector<std::optional<Hit>> hits(16);
    const BvhOrigin origin = make_bvh_origin(bvh, eye);
    first_hits_bvh(scene, bvh, origin, rays, min_t, hits);
    const bool cull = detail::bundle_misses_tree(origin, rays.data(), 16, min_t);
    bool tree_hit = false;
    for (int r = 0; r < 16 && failures < 5; ++r) {
      const std::optional<Hit> expected = first_hit(scene, rays[r], min_t);
      const bool same = same_hit(expected, hits[r]);
      const bool hits_tree = first_hit(tree_only, rays[r], min_t).has_value();
      tree_hit = tree_hit || hits_tree;
      if (!same || (cull && hits_tree)) {
        ++failures;
        ADD_FAILURE() << "bundle " << bundle << " ray " << r << " from (" << eye.transpose() << ") direction ("
                      << rays[r].direction.transpose() << ") min_t " << min_t << (cull ? " culled" : " walked")
                      << ": exact " << describe(expected) << ", fast " << describe(hits[r]);
      }
    }
    culled += cull;
    kept_without_tree_hits += !cull && !tree_hit;
    with_tree_hits += tree_hit;
  }
  // Every branch is taken often: culled, walked with no tree hit (the outline's grazers), walked with hits.
  EXPECT_GT(culled, 3000);
  EXPECT_GT(kept_without_tree_hits, 300);
  EXPECT_GT(with_tree_hits, 3000);
  std::cout << "culled " << culled << ", walked without a tree hit " << kept_without_tree_hits << ", with tree hits "
            << with_tree_hits << "\n";
}

TEST(Bvh, EmptyScenesAndMeshes) {
  const std::vector<Ray> rays = random_rays(200, Vector3d(-2, -2, -2), Vector3d(2, 2, 2), nullptr, 1);
  expect_same_hits(scene_of({}), rays, 1.0, "empty scene");
  expect_same_hits(scene_of({Mesh{}}), rays, 0.0, "empty mesh");
  expect_same_hits(scene_of({Mesh{}, Plane{{0, 0, -1}, {0, 0, 1}}, Mesh{}}), rays, 0.0, "planes only");
  const SceneBvh bvh = build_scene_bvh(scene_of({Mesh{}}));
  EXPECT_TRUE(bvh.nodes.empty());
}

TEST(Bvh, CourseScenesPixelByPixel) {
  const auto seeds = testing::seed_scenes_folder();
  if (!seeds) GTEST_SKIP() << "../shared/seed-scenes is absent";
  for (const char* name : {"triangle", "sphere-and-plane", "two-spheres-and-plane", "inside-a-sphere",
                           "sphere-packing", "bunny"}) {
    const Scene scene = load_scene(*seeds / "data" / (std::string(name) + ".json"));
    const SceneBvh bvh = build_scene_bvh(scene);
    const int hits = expect_same_hits(scene, bvh, viewing_rays(scene.camera, 320, 180), 1.0, name);
    EXPECT_GT(hits, 0) << name;
    // Random rays through the same scene, from near the camera and from inside it.
    const Vector3d eye = scene.camera.eye;
    expect_same_hits(scene, bvh, random_rays(3000, eye - Vector3d(3, 3, 3), eye + Vector3d(3, 3, 3), nullptr, 2),
                     0.0, std::string(name) + " random rays");
  }
}

// A closed mesh, a height field or a soup, with a plane and a sphere, seen by the
// camera and by random rays from inside and outside.
void expect_same_hits_on_mesh(const Mesh& mesh, const std::string& name) {
  const Scene scene = scene_of({mesh, Plane{{0, 0, -1.5}, {0, 0, 1}}, Sphere{{0.3, 0.2, 0.1}, 0.3}});
  const SceneBvh bvh = build_scene_bvh(scene);
  expect_same_hits(scene, bvh, viewing_rays(scene.camera, 160, 90, 2), 1.0, name + " view");
  const int inside = expect_same_hits(
      scene, bvh, random_rays(2000, Vector3d(-0.5, -0.5, -0.5), Vector3d(0.5, 0.5, 0.5), &mesh, 3), 0.0,
      name + " from inside");
  const int outside = expect_same_hits(
      scene, bvh, random_rays(2000, Vector3d(-4, -4, -4), Vector3d(4, 4, 4), &mesh, 4), 1e-9,
      name + " from outside");
  EXPECT_GT(inside, 500) << name;
  EXPECT_GT(outside, 500) << name;
  // The same mesh with float corners: a tree of float packets (the sphere's doubles as
  // bits), small as it is.
  const testing::FloatCornersWheneverExact whenever_exact;
  const Mesh rounded = testing::with_float_corners(mesh);
  const Scene float_scene = scene_of({rounded, Plane{{0, 0, -1.5}, {0, 0, 1}}, Sphere{{0.3, 0.2, 0.1}, 0.3}});
  const SceneBvh float_bvh = build_scene_bvh(float_scene);
  ASSERT_FALSE(float_bvh.float_packets.empty()) << name;
  EXPECT_TRUE(float_bvh.packets.empty()) << name;
  expect_same_hits(float_scene, float_bvh, viewing_rays(float_scene.camera, 160, 90, 2), 1.0, name + " float view");
  const int float_inside = expect_same_hits(
      float_scene, float_bvh, random_rays(2000, Vector3d(-0.5, -0.5, -0.5), Vector3d(0.5, 0.5, 0.5), &rounded, 3),
      0.0, name + " float corners from inside");
  EXPECT_GT(float_inside, 500) << name;
}

// A tree holds float corners exactly when every triangle corner is a float (a sphere's
// doubles are kept as bits) and, by default, its double packets would exceed 2 MiB; and
// then answers as the double tree of the same scene does: the same hits, t bits and
// normals (from the packets' listed corners).
TEST(Bvh, FloatCornersWhereEveryCornerIsAFloat) {
  {
    // The default: only a big tree.
    const Mesh small = testing::with_float_corners(make_height_field(40, 5));
    const Mesh big = testing::with_float_corners(make_height_field(150, 5));
    const SceneBvh small_bvh = build_scene_bvh(scene_of({small})), big_bvh = build_scene_bvh(scene_of({big}));
    EXPECT_TRUE(small_bvh.float_packets.empty());
    EXPECT_FALSE(big_bvh.float_packets.empty());
    EXPECT_GT(big_bvh.float_packets.size() * sizeof(BvhPacket), std::size_t{2} << 20);
  }
  const testing::FloatCornersWheneverExact whenever_exact;
  const Mesh knot = testing::with_float_corners(make_torus_knot(2, 3, 1, 0.25, 300, 16));
  const Plane floor{{0, 0, -1.5}, {0, 0, 1}};
  const Triangle single{{Vector3d(0.5, 0.25, 0.125), Vector3d(-1, 0, 2), Vector3d(0, 1.5, -0.75)}};
  const Scene scene = scene_of({knot, floor, single, Sphere{{0.3, 0.2, 0.1}, 0.3}, Sphere{{-0.7, 0.1, 0.2}, 0.1}});
  const SceneBvh float_bvh = build_scene_bvh(scene);
  EXPECT_FALSE(float_bvh.float_packets.empty());
  EXPECT_TRUE(float_bvh.packets.empty());
  detail::set_float_corners(detail::FloatCorners::never);
  const SceneBvh double_bvh = build_scene_bvh(scene);
  detail::set_float_corners(detail::FloatCorners::whenever_exact);
  EXPECT_TRUE(double_bvh.float_packets.empty());
  EXPECT_EQ(double_bvh.packets.size(), float_bvh.float_packets.size());
  EXPECT_LT(bvh_memory_bytes(float_bvh), bvh_memory_bytes(double_bvh) * 7 / 10);  // packets 176 B, not 320
  // One corner that is not a float, and the tree keeps double corners.
  Triangle off = single;
  off.corners[1].x() = 0.1;
  EXPECT_TRUE(build_scene_bvh(scene_of({knot, off})).float_packets.empty());
  Mesh off_mesh = knot;
  off_mesh.vertices.back().z() += 0x1p-40;
  EXPECT_TRUE(build_scene_bvh(scene_of({off_mesh})).float_packets.empty());
  EXPECT_FALSE(build_scene_bvh(scene_of({knot, Sphere{{0, 0, 0}, 0.1 + 0x1p-30}})).float_packets.empty());
  // Coordinates at the edges of float's precision and range (a float value or not).
  const std::pair<double, bool> edges[] = {
      {1 + 0x1p-23, true},  {1 + 0x1p-24, false}, {3 * 0x1p-149, true}, {0x1p-150, false},
      {0x1.fffffep127, true}, {0x1p128, false},   {-0x1p-126 * (1 + 0x1p-23), true},
      {0x1p-127 * (1 + 0x1p-23), false}, {0x1p-1074, false}, {-0.0, true}};
  for (const auto& [x, is_float] : edges) {
    const Triangle edge{{Vector3d(x, 0, 0), Vector3d(0, 1, 0), Vector3d(0, 0, 1)}};
    EXPECT_EQ(build_scene_bvh(scene_of({knot, edge})).float_packets.empty(), !is_float) << x;
  }
  // The same answers from both trees, and the exhaustive loop's.
  const std::vector<Ray> rays = random_rays(3000, Vector3d(-3, -3, -3), Vector3d(3, 3, 3), &knot, 21);
  const int hits = expect_same_hits(scene, float_bvh, rays, 0.0, "float corners");
  EXPECT_GT(hits, 1000);
  expect_same_hits(scene, double_bvh, rays, 0.0, "double corners");
}

// Every kernel must agree, not only the best one this CPU has (which runs everywhere else here).
void expect_same_hits_with_kernel(detail::TraversalKernel kernel, const std::string& name) {
  if (!detail::traversal_kernel_available(kernel)) GTEST_SKIP() << name << ": not on this CPU";
  detail::limit_traversal_kernel(kernel);
  // The AVX-512 leaf test at every leaf where it pays, whatever the thread's recent leaves.
  detail::set_wide_leaf_policy(detail::WideLeafPolicy::always);
  expect_same_hits_on_mesh(make_torus_knot(2, 3, 1, 0.25, 300, 16), name);
  expect_same_hits_on_mesh(make_height_field(60, 7), name + " height field");
  detail::set_wide_leaf_policy(detail::WideLeafPolicy::adaptive);
  detail::limit_traversal_kernel(detail::TraversalKernel::avx512);
}
TEST(Bvh, GenericKernel) { expect_same_hits_with_kernel(detail::TraversalKernel::generic, "generic kernel"); }
TEST(Bvh, Avx2Kernel) { expect_same_hits_with_kernel(detail::TraversalKernel::avx2, "AVX2 kernel"); }
TEST(Bvh, Avx512Kernel) { expect_same_hits_with_kernel(detail::TraversalKernel::avx512, "AVX-512 kernel"); }

TEST(Bvh, UvSphere) { expect_same_hits_on_mesh(make_uv_sphere({0.1, -0.2, 0.05}, 1, 60, 90), "uv sphere"); }
TEST(Bvh, TorusKnot) { expect_same_hits_on_mesh(make_torus_knot(2, 3, 1, 0.25, 600, 24), "torus knot"); }
TEST(Bvh, HeightField) { expect_same_hits_on_mesh(make_height_field(90, 5), "height field"); }
TEST(Bvh, RandomSoup) { expect_same_hits_on_mesh(make_random_soup(20000, 9), "random soup"); }

// A million triangles: the build and a subsample of rays (the exhaustive loop is the slow part).
TEST(Bvh, MillionTriangleMesh) {
  const Mesh mesh = make_torus_knot(3, 5, 1, 0.2, 10000, 50);
  ASSERT_EQ(mesh.triangles.size(), 1000000u);
  const Scene scene = scene_of({mesh});
  const SceneBvh bvh = build_scene_bvh(scene);
  EXPECT_EQ(bvh.primitive_count, 1000000u);
  expect_same_hits(scene, bvh, viewing_rays(scene.camera, 160, 90, 9), 1.0, "1M view");
  expect_same_hits(scene, bvh, random_rays(150, Vector3d(-1.5, -1.5, -1.5), Vector3d(1.5, 1.5, 1.5), &mesh, 5),
                   0.0, "1M random");
}

// Duplicated and coplanar overlapping triangles: ties must go to the lower object,
// then the lower triangle, exactly as in the exhaustive loop.
TEST(Bvh, DuplicateAndCoplanarTrianglesKeepTheTieRule) {
  Mesh grid = make_height_field(40, 1);
  for (Vector3d& v : grid.vertices) v.z() = 0;  // flat: every triangle in z = 0
  Mesh doubled = grid;
  for (const auto& t : grid.triangles) doubled.triangles.push_back(t);          // same triangles again
  for (const auto& t : grid.triangles) doubled.triangles.push_back({t[2], t[0], t[1]});  // rotated corners
  Mesh shifted = grid;  // overlapping coplanar grid, offset by half a cell
  for (Vector3d& v : shifted.vertices) v.x() += 0.025;
  const Triangle single{{Vector3d(-1, -1, 0), Vector3d(1, -1, 0), Vector3d(0, 1, 0)}};
  const Scene scene = scene_of({doubled, shifted, single, doubled, Plane{{0, 0, 0}, {0, 0, 1}}});
  const SceneBvh bvh = build_scene_bvh(scene);
  const int hits = expect_same_hits(scene, bvh, viewing_rays(scene.camera, 160, 90, 2), 1.0, "coplanar view");
  EXPECT_GT(hits, 1000);
  expect_same_hits(scene, bvh, random_rays(2000, Vector3d(-1, -1, 0.1), Vector3d(1, 1, 2), &grid, 6), 0.0,
                   "coplanar random");
  // Rays exactly along the shared edges and through shared vertices.
  std::vector<Ray> rays;
  for (const Vector3d& v : grid.vertices) rays.push_back({v + Vector3d(0.01, 0.02, 1), Vector3d(-0.01, -0.02, -1)});
  expect_same_hits(scene, bvh, rays, 0.0, "coplanar vertices");
}

// 100,000 copies of one triangle: the build must stay shallow and fast.
TEST(Bvh, IdenticalTrianglesBuildShallow) {
  Mesh mesh;
  mesh.vertices = {Vector3d(-1, -1, 0), Vector3d(1, -1, 0.2), Vector3d(0, 1, -0.1)};
  mesh.triangles.assign(100000, {0, 1, 2});
  const Scene scene = scene_of({mesh});
  const auto start = std::chrono::steady_clock::now();
  const SceneBvh bvh = build_scene_bvh(scene);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_LE(bvh.max_depth, 16);
  expect_same_hits(scene, bvh, viewing_rays(scene.camera, 16, 9), 1.0, "identical triangles");

  // Triangles collapsed to points or segments with two equal corners can never be hit.
  Mesh points;
  points.vertices = {Vector3d(0.5, 0.5, 0), Vector3d(0.2, 0.1, 0.3)};
  points.triangles.assign(50000, {0, 0, 0});
  points.triangles.insert(points.triangles.end(), 50000, {0, 1, 1});
  const Scene degenerate = scene_of({points});
  EXPECT_EQ(build_scene_bvh(degenerate).primitive_count, 0u);
  expect_same_hits(degenerate, random_rays(300, Vector3d(-1, -1, -1), Vector3d(1, 1, 1), &points, 7), 0.0,
                   "point triangles");
}

// Triangles spaced exponentially along a line: binned splits peel a few off at a
// time, so the tree is deep; the build and the walk must stay correct.
TEST(Bvh, ExponentiallySpacedTrianglesMakeADeepTreeThatStaysExact) {
  Mesh mesh;
  for (int k = 0; k < 3000; ++k) {
    const double x = std::pow(1.02, k) - 1;
    const auto first = static_cast<std::int32_t>(mesh.vertices.size());
    mesh.vertices.insert(mesh.vertices.end(), {Vector3d(x, -1, -1), Vector3d(x, 1, -1), Vector3d(x, 0, 1)});
    mesh.triangles.push_back({first, first + 1, first + 2});
  }
  const Scene scene = scene_of({mesh});
  const SceneBvh bvh = build_scene_bvh(scene);
  std::vector<Ray> rays;
  std::mt19937_64 random(12);
  std::uniform_real_distribution<double> unit(-0.5, 0.5);
  for (int k = 0; k < 2000; ++k)
    rays.push_back({Vector3d(std::pow(1.02, k % 2900) - 1.5, unit(random), unit(random)),
                    Vector3d(k % 2 ? 1 : -1, 0.01 * unit(random), 0.01 * unit(random))});
  const int hits = expect_same_hits(scene, bvh, rays, 0.0, "exponential spacing");
  EXPECT_GT(hits, 1000);
}

// Many spheres, some overlapping, some tiny, with triangles among them.
TEST(Bvh, ManySpheres) {
  std::mt19937_64 random(11);
  std::uniform_real_distribution<double> unit(-1, 1), radius(0.001, 0.2);
  std::vector<Object> objects;
  for (int k = 0; k < 3000; ++k)
    objects.push_back(Sphere{{unit(random), unit(random), unit(random)}, radius(random)});
  objects.push_back(make_uv_sphere({0, 0, 0}, 0.5, 10, 16));
  objects.push_back(Sphere{{0, 0, 0}, 0.5});  // coincides with the mesh sphere
  const Scene scene = scene_of(std::move(objects));
  const SceneBvh bvh = build_scene_bvh(scene);
  expect_same_hits(scene, bvh, viewing_rays(scene.camera, 160, 90), 1.0, "spheres view");
  expect_same_hits(scene, bvh, random_rays(5000, Vector3d(-2, -2, -2), Vector3d(2, 2, 2), nullptr, 8), 0.0,
                   "spheres random");
}

// Axis-aligned geometry and axis-parallel rays that start on box faces.
TEST(Bvh, AxisParallelRaysOnBoxFaces) {
  Mesh cube = make_uv_sphere({0, 0, 0}, 1, 2, 4);  // an octahedron: corners on the axes
  const Scene scene = scene_of({cube, Triangle{{Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0)}}});
  const SceneBvh bvh = build_scene_bvh(scene);
  std::vector<Ray> rays;
  const double offsets[] = {-1, -0.5, 0, 0.5, 1, std::nextafter(1.0, 2.0), 1e-300};
  for (double x : offsets)
    for (double y : offsets)
      for (int axis = 0; axis < 3; ++axis)
        for (double sign : {-1.0, 1.0}) {
          Vector3d origin(x, y, 0), direction(0, 0, 0);
          origin[axis] = -2 * sign;
          direction[axis] = sign;
          rays.push_back({origin, direction});
          origin[axis] = 0;  // starting inside, on the triangle's plane
          rays.push_back({origin, direction});
        }
  expect_same_hits(scene, bvh, rays, 0.0, "axis-parallel min_t 0");
  expect_same_hits(scene, bvh, rays, 1.0, "axis-parallel min_t 1");
}

// The single-ray walk's fused box test is taken only for origins within 32 extents of a
// scene of coordinates up to 2^15 (fused_box_test_is_sound), and there loses nothing:
// rays aimed at every vertex and edge midpoint (hits on the boxes' faces and corners)
// from just inside and just outside that limit, and from far beyond it, at several
// scales, give first_hit's answers.
TEST(Bvh, FusedBoxTestOnlyWithinItsBound) {
  const auto box_ray_of = [](const Ray& ray) {
    float below[3], above[3];
    detail::make_origin_brackets(ray.origin, below, above);
    detail::BoxRay box_ray;
    const double largest = ray.direction.cwiseAbs().maxCoeff();
    detail::make_box_ray(ray, below, above, 0.0, detail::box_exponent(largest), box_ray);
    return box_ray;
  };
  const Vector3d toward(0.6, -0.48, 0.64);  // a unit vector
  EXPECT_TRUE(detail::fused_box_test_is_sound(1.0, box_ray_of({Vector3d(31, -31, 31.9), -toward})));
  EXPECT_FALSE(detail::fused_box_test_is_sound(1.0, box_ray_of({Vector3d(1, -33, 0), -toward})));
  EXPECT_TRUE(detail::fused_box_test_is_sound(0x1p15, box_ray_of({0x1p19 * toward, -toward})));
  EXPECT_FALSE(detail::fused_box_test_is_sound(0x1p16, box_ray_of({Vector3d(1, 0, 0), -toward})));

  std::mt19937_64 random(3170);
  for (const double scale : {1.0, 0x1p-40, 0x1p10, 0x1p14, 0x1p15, 0x1p16}) {
    Mesh mesh = make_uv_sphere({0.1, -0.2, 0.05}, 1, 12, 20);
    for (Vector3d& v : mesh.vertices) v *= scale;
    const Scene scene = scene_of({mesh});
    const SceneBvh bvh = build_scene_bvh(scene);
    std::vector<Vector3d> targets = mesh.vertices;
    for (const auto& t : mesh.triangles)
      for (int e = 0; e < 3; ++e) targets.push_back((mesh.vertices[t[e]] + mesh.vertices[t[(e + 1) % 3]]) / 2);
    for (const double distance : {2.0, 30.0, 34.0, 1024.0, 65536.0}) {
      std::vector<Ray> rays;
      int fused = 0;
      for (const Vector3d& target : targets) {
        const Vector3d origin = target + distance * bvh.extent * random_direction(random).normalized();
        rays.push_back({origin, target - origin});
        fused += detail::fused_box_test_is_sound(bvh.extent, box_ray_of(rays.back()));
      }
      const std::string what = "scale " + std::to_string(scale) + ", distance " + std::to_string(distance);
      EXPECT_GT(expect_same_hits(scene, bvh, rays, 0.0, what), static_cast<int>(rays.size()) / 3) << what;
      // Origins within 32 extents take the fused test at the scales it allows, the others never.
      if (distance < 30 && scale <= 0x1p14) {
        EXPECT_EQ(fused, static_cast<int>(rays.size())) << what;
      }
      if (distance > 1000 || scale > 0x1p15) {
        EXPECT_EQ(fused, 0) << what;
      }
    }
  }
}

// Rays the float traversal cannot vouch for fall back to the exhaustive search.
TEST(Bvh, UnusualRaysAndLimits) {
  const Mesh mesh = make_uv_sphere({0, 0, 0}, 1, 20, 30);
  const Scene scene = scene_of({mesh, Sphere{{2, 0, 0}, 0.5}, Plane{{0, 0, -2}, {0, 0, 1}}});
  const SceneBvh bvh = build_scene_bvh(scene);
  const double nan = std::nan("");
  const std::vector<Ray> rays = {
      {Vector3d(0, 0, 5), Vector3d(0, 0, 0)},             // zero direction
      {Vector3d(0, 0, 5), Vector3d(nan, 0, -1)},          // not a number
      {Vector3d(1e12, 0, 0), Vector3d(-1, 1e-13, 0)},     // very far away
      {Vector3d(0, 0, 5), Vector3d(1e-200, 1e-201, -1e-200)},
      {Vector3d(0, 0, 5), Vector3d(1e200, 0, -1e200)},
      {Vector3d(0.1, 0.1, 0.1), Vector3d(0, 0, 1)},
  };
  for (double min_t : {-1.0, 0.0, 1.0, 1e300, -std::numeric_limits<double>::infinity()})
    expect_same_hits(scene, bvh, rays, min_t, "unusual rays");
  expect_same_hits(scene, bvh, random_rays(500, Vector3d(-2, -2, -2), Vector3d(2, 2, 2), &mesh, 9), -0.5,
                   "negative min_t");
}

// Bundles traced with an eye's precomputed values (as render() traces them) must
// match first_hit bit for bit, on the eye's viewing rays and, through the
// fallback, on bundles that start elsewhere; several planes exercise the shared
// plane numerators and their tie rule (two coincide).
TEST(Bvh, SharedEyeBundles) {
  const Scene scene = scene_of({make_torus_knot(2, 3, 1, 0.3, 300, 16), Plane{{0, 0, -1}, {0, 0, 1}},
                                Plane{{-2, 0, 0}, {1, 0, 0}}, Plane{{0, 0, -1}, {0, 0, 2}},
                                Sphere{{0.5, 0.5, 0.5}, 0.3}, Plane{{0, -1, 0}, {0, 1, 0}}});
  const SceneBvh bvh = build_scene_bvh(scene);
  const BvhOrigin eye = make_bvh_origin(bvh, scene.camera.eye);
  std::vector<Ray> rays = viewing_rays(scene.camera, 120, 68);
  const std::vector<Ray> elsewhere = random_rays(400, Vector3d(-3, -3, -3), Vector3d(3, 3, 3), nullptr, 11);
  rays.insert(rays.end(), elsewhere.begin(), elsewhere.end());
  const std::size_t stride = testing::reference_stride();
  int failures = 0, plane_hits = 0;
  for (std::size_t k = 0; k + 4 <= rays.size() && failures < 5; k += 4) {
    const std::array<Ray, 4> four{rays[k], rays[k + 1], rays[k + 2], rays[k + 3]};
    const auto found = intersect_scene_bvh4(bvh, eye, four, 1.0);
    for (int r = 0; r < 4; ++r) {
      plane_hits += found[r] && std::holds_alternative<Plane>(scene.objects[found[r]->object]);
      if ((k + r) % stride != 0) continue;
      const auto expected = first_hit(scene, four[r], 1.0);
      bool same = expected.has_value() == found[r].has_value();
      if (same && expected) {
        same = expected->object == found[r]->object && expected->triangle == found[r]->triangle &&
               bits(expected->t) == bits(found[r]->t);
      }
      if (!same) {
        ++failures;
        ADD_FAILURE() << "ray " << k + r << " differs from first_hit";
      }
    }
  }
  EXPECT_GT(plane_hits, 100);
}

// The batch form with every ray's own origin and min_t, on a tree small enough for single
// walks and one big enough for interleaved walks: rays are set up four at a time side by
// side (their own plane numerators, brackets and min_t), and every ray must match
// first_hit bit for bit. Planes in front of and behind the mesh, two of them equal, and
// rays from a plane's own surface (t = 0) and from far away.
TEST(Bvh, BatchFormWithOwnOriginsAndMinT) {
  const Plane floor{{0, 0, -1}, {0, 0, 1}};
  const std::vector<Object> planes = {Plane{{-2, 0, 0}, {1, 0, 0}}, floor, Plane{{0, 0, -1}, {0, 0, 2}},
                                      Plane{{0, -1, 0}, {0.6, 0.8, 0}}, floor};
  bool interleaved = false;
  // A small tree, one big enough for interleaved walks, and planes alone (no tree).
  // (The last height field has float corners: a big tree of float packets.)
  const Mesh float_field = testing::with_float_corners(make_height_field(150, 5));
  const Mesh meshes[] = {make_torus_knot(2, 3, 1, 0.3, 300, 16), make_height_field(150, 5), Mesh{}, float_field};
  for (const Mesh& mesh : meshes) {
    std::vector<Object> objects = planes;
    const bool float_corners = &mesh == &meshes[3];
    if (!mesh.triangles.empty()) {
      objects.insert(objects.begin() + 1, mesh);
      objects.push_back(Sphere{{0.5, 0.5, 0.5}, 0.3});
    }
    const Scene scene = scene_of(objects);
    const SceneBvh bvh = build_scene_bvh(scene);
    EXPECT_EQ(bvh.float_packets.empty(), !float_corners);
    if (float_corners) {
      EXPECT_TRUE(detail::walks_wait_for_memory(bvh)) << "the float height field's tree should be above 2 MiB";
    }
    interleaved = interleaved || detail::walks_wait_for_memory(bvh);
    std::vector<Ray> rays = random_rays(2000, Vector3d(-3, -3, -3), Vector3d(3, 3, 3), mesh.triangles.empty() ? nullptr : &mesh, 12);
    const std::vector<Ray> far = random_rays(200, Vector3d(-300, -300, -300), Vector3d(300, 300, 300), nullptr, 13);
    rays.insert(rays.end(), far.begin(), far.end());
    for (int k = 0; k < 64; ++k) rays.push_back(Ray{Vector3d(0.1 * k - 3, 0.05 * k, -1), Vector3d(0.3, -0.2, 1)});
    std::mt19937 generator(14);
    const double choices[] = {0.0, 1e-3, 0.5, 1.0, 2.0, 0.0};
    std::vector<double> min_t(rays.size());
    for (double& m : min_t) m = choices[generator() % std::size(choices)];
    std::vector<std::optional<PreliminaryHit>> found(rays.size());
    constexpr std::size_t chunk = 29;  // groups of eight, then fours and single rays at a chunk's end
    for (std::size_t first = 0; first < rays.size(); first += chunk) {
      const std::size_t size = std::min(chunk, rays.size() - first);
      intersect_scene_bvh(bvh, std::span(rays).subspan(first, size), std::span(min_t).subspan(first, size),
                          std::span(found).subspan(first, size));
    }
    const std::size_t stride = testing::reference_stride();
    int failures = 0, plane_hits = 0, hits = 0;
    for (std::size_t k = 0; k < rays.size() && failures < 5; ++k) {
      hits += found[k].has_value();
      plane_hits += found[k] && std::holds_alternative<Plane>(scene.objects[found[k]->object]);
      if (k % stride != 0) continue;
      const auto expected = first_hit(scene, rays[k], min_t[k]);
      bool same = expected.has_value() == found[k].has_value();
      if (same && expected) {
        same = expected->object == found[k]->object && expected->triangle == found[k]->triangle &&
               bits(expected->t) == bits(found[k]->t);
      }
      if (!same) {
        ++failures;
        ADD_FAILURE() << "ray " << k << " min_t " << min_t[k] << " differs from first_hit";
      }
    }
    EXPECT_GT(plane_hits, 300);
    if (!mesh.triangles.empty()) {
      EXPECT_GT(hits - plane_hits, 500);
    }
  }
  EXPECT_TRUE(interleaved) << "the height field's tree should be big enough for interleaved walks";
}

// Blocks of 4 x 4 pixels, as the renderer traces them, through first_hits_bvh: bundles
// of sixteen rays that share slabs (the interval test over their reciprocals, then
// per child), and bundles whose rays go different ways along an axis (per-ray
// tests), from narrow and very wide cameras and from one looking straight down an axis.
TEST(Bvh, PixelBlocksThroughFirstHits) {
  const Mesh knot = make_torus_knot(2, 3, 1, 0.3, 400, 16);
  const std::vector<Camera> cameras = {
      make_camera({0, 0, 3}, {0, 0, -1}, {0, 1, 0}, 1, 1.6, 0.9),          // the usual view
      make_camera({0.3, -0.2, 2.5}, {-0.1, 0.05, -1}, {0, 1, 0}, 0.2, 3.2, 1.8),  // about 165 degrees wide
      make_camera({0, 0, 3}, {0, 0, -1}, {0, 1, 0}, 8, 1.6, 0.9),          // narrow: nearly parallel rays
      make_camera({0, 0, 2.5}, {0, 0, -1}, {1, 0, 0}, 1, 1.0, 1.0)};       // straight down -z, centred
  const std::size_t stride = testing::reference_stride();
  std::size_t block = 0;
  int hits = 0, failures = 0;
  for (const Camera& camera : cameras) {
    Scene scene = scene_of({knot, Plane{{0, 0, -1}, {0, 0, 1}}, Sphere{{0.4, 0.3, 0.2}, 0.25}});
    scene.camera = camera;
    const SceneBvh bvh = build_scene_bvh(scene);
    const BvhOrigin eye = make_bvh_origin(bvh, camera.eye);
    const int width = 96, height = 64;
    for (int i0 = 0; i0 < height; i0 += 4)
      for (int j0 = 0; j0 < width; j0 += 4) {
        std::array<Ray, 16> rays;
        for (int k = 0; k < 16; ++k) rays[k] = viewing_ray(camera, i0 + k / 4, j0 + k % 4, width, height);
        std::array<std::optional<Hit>, 16> found;
        first_hits_bvh(scene, bvh, eye, rays, 1.0, found);
        ++block;
        for (int k = 0; k < 16 && failures < 5; ++k) {
          hits += found[k].has_value();
          if ((block + static_cast<std::size_t>(k)) % stride != 0) continue;  // a different pixel of the block each block
          const auto expected = first_hit(scene, rays[k], 1.0);
          bool same = expected.has_value() == found[k].has_value();
          if (same && expected) {
            same = expected->object == found[k]->object && expected->triangle == found[k]->triangle &&
                   bits(expected->t) == bits(found[k]->t);
            for (int axis = 0; axis < 3; ++axis)
              same = same && bits(expected->normal[axis]) == bits(found[k]->normal[axis]);
          }
          if (!same) {
            ++failures;
            ADD_FAILURE() << "pixel (" << i0 + k / 4 << ", " << j0 + k % 4 << ") differs from first_hit";
          }
        }
      }
  }
  EXPECT_GT(hits, 10000);
}

Image render_in_arena(const Scene& scene, RenderOptions options, int threads) {
  tbb::task_arena arena(threads);
  Images images;
  arena.execute([&] { images = render(scene, options); });
  return images.normal;
}

TEST(Bvh, RenderIsTheSameForAnyThreadCountAndAccelerator) {
  const Scene scene = scene_of({make_torus_knot(2, 3, 1, 0.3, 300, 16), Plane{{0, 0, -1}, {0, 0, 1}},
                                Sphere{{0.5, 0.5, 0.5}, 0.3}});
  RenderOptions options{96, 54, {}};
  const Image bvh_one = render_in_arena(scene, options, 1);
  const Image bvh_two = render_in_arena(scene, options, 2);
  options.accelerator = Accelerator::exhaustive;
  const Image exhaustive = render_in_arena(scene, options, 2);
  EXPECT_EQ(bvh_one.pixels, bvh_two.pixels);
  EXPECT_EQ(bvh_one.pixels, exhaustive.pixels);
  RenderStats stats;
  options.accelerator = Accelerator::bvh;
  render(scene, options, stats);
  EXPECT_GT(stats.build_ms, 0);
  EXPECT_GT(stats.render_ms, 0);
}

// The command: --accelerator picks the path (same images), --repeat reports the
// median, and --stats reports the BVH's build time.
TEST(Bvh, CommandAcceleratorAndRepeat) {
  testing::TemporaryFolder folder;
  std::string images[2];
  const char* accelerators[2] = {"bvh", "exhaustive"};
  for (int k = 0; k < 2; ++k) {
    const auto output = folder.path() / accelerators[k];
    const auto result = testing::run_raycast({"render", RAYCAST_DEFAULT_SCENE, "-W", "64", "-H", "36", "--format", "ppm",
                                              "--stats", "--repeat", "3", "--accelerator", accelerators[k], "-o",
                                              output.string()});
    ASSERT_EQ(result.exit_code, 0) << result.err;
    const auto stats = nlohmann::json::parse(result.out);
    EXPECT_EQ(stats["accelerator"], accelerators[k]);
    EXPECT_EQ(stats["repeat"], 3);
    if (k == 0) {
      EXPECT_GT(stats["build_ms"].get<double>(), 0);
    } else {
      EXPECT_EQ(stats["build_ms"].get<double>(), 0);
    }
    std::ifstream in(output / "normal.ppm", std::ios::binary);
    images[k].assign(std::istreambuf_iterator<char>(in), {});
  }
  EXPECT_FALSE(images[0].empty());
  EXPECT_EQ(images[0], images[1]);
  const auto bad = testing::run_raycast({"render", RAYCAST_DEFAULT_SCENE, "--accelerator", "kd-tree"});
  EXPECT_EQ(bad.exit_code, 2);
}

}  // namespace
}  // namespace raycast
