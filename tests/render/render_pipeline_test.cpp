// The renderer's pixel pipeline (issue 9, section 2): the rays it generates per
// image are viewing_ray's bit for bit, and scenes with nothing in the tree (empty,
// planes only), which skip the walk, render exactly as the exhaustive loop does.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <bit>
#include <cstdint>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "render/ray_grid.h"
#include "raycast/bvh.h"
#include "raycast/camera.h"
#include "raycast/first_hit.h"
#include "raycast/render.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

// Every pixel's ray from the grid against viewing_ray, bit for bit.
void expect_grid_is_viewing_ray(const Camera& camera, int width, int height, const std::string& what) {
  const detail::RayGrid grid = detail::make_ray_grid(camera, width, height);
  int failures = 0;
  for (int i = 0; i < height && failures < 5; ++i)
    for (int j = 0; j < width && failures < 5; ++j) {
      const Ray expected = viewing_ray(camera, i, j, width, height), actual = detail::grid_ray(grid, i, j);
      bool same = true;
      for (int axis = 0; axis < 3; ++axis)
        same = same && bits(expected.origin[axis]) == bits(actual.origin[axis]) &&
               bits(expected.direction[axis]) == bits(actual.direction[axis]);
      if (!same) {
        ++failures;
        ADD_FAILURE() << what << ": pixel (" << i << ", " << j << "): viewing_ray " << expected.direction.transpose()
                      << ", grid " << actual.direction.transpose();
      }
    }
}

// visit(camera, width, height, name) for twenty random cameras and image sizes.
template <typename Visit>
void for_random_cameras(std::uint64_t seed, const Visit& visit) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> coordinate(-3, 3), size(0.1, 4);
  std::uniform_int_distribution<int> pixels(1, 300);
  for (int k = 0; k < 20; ++k) {
    const Vector3d eye(coordinate(random), coordinate(random), coordinate(random));
    const Vector3d look(coordinate(random), coordinate(random), coordinate(random));
    const Vector3d up(coordinate(random), coordinate(random), coordinate(random));
    const Camera camera = make_camera(eye, look, up, size(random), size(random), size(random));
    const int width = pixels(random), height = pixels(random);
    visit(camera, width, height, "random camera " + std::to_string(k));
  }
}

TEST(RenderPipeline, GridRaysAreViewingRaysBitForBit) {
  expect_grid_is_viewing_ray(make_camera({0, 0, 5}, {0, 0, -1}, {0, 1, 0}, 3, 1.7777777778, 1), 1920, 1080, "course camera");
  expect_grid_is_viewing_ray(make_camera({0, 0, 5}, {0, 0, -1}, {0, 1, 0}, 3, 1.7777777778, 1), 1, 1, "one pixel");
  for_random_cameras(11, [](const Camera& camera, int width, int height, const std::string& what) {
    expect_grid_is_viewing_ray(camera, width, height, what);
  });
  // An off-centre pinhole camera (non-zero shifts).
  Eigen::Matrix3d intrinsics;
  intrinsics << 500, 0, 301.5, 0, 480, 170.25, 0, 0, 1;
  Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
  pose.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  pose.topRightCorner<3, 1>() = Vector3d(0.5, -1, 4);
  expect_grid_is_viewing_ray(make_pinhole_camera(intrinsics, pose, 640, 360), 640, 360, "pinhole camera");
}

// block_hull against the least and greatest direction components of the block's grid
// rays (as values: a zero's sign may differ), over every 4 x 4 block of the image and
// some blocks of other sizes; finite exactly when every component of every ray is.
void expect_block_hulls_are_the_rays_hulls(const detail::RayGrid& grid, int width, int height,
                                           const std::string& what) {
  std::mt19937_64 random(width * 7919 + height);
  int failures = 0;
  const auto check = [&](int i0, int i1, int j0, int j1) {
    const detail::DirectionHull hull = detail::block_hull(grid, i0, i1, j0, j1);
    double lo[3], hi[3];
    bool finite = true;
    for (int axis = 0; axis < 3; ++axis) lo[axis] = INFINITY, hi[axis] = -INFINITY;
    for (int i = i0; i < i1; ++i)
      for (int j = j0; j < j1; ++j) {
        const Ray ray = detail::grid_ray(grid, i, j);
        for (int axis = 0; axis < 3; ++axis) {
          finite = finite && std::isfinite(ray.direction[axis]);
          lo[axis] = std::min(lo[axis], ray.direction[axis]), hi[axis] = std::max(hi[axis], ray.direction[axis]);
        }
      }
    bool same = hull.finite == finite;
    if (finite)
      for (int axis = 0; axis < 3; ++axis) same = same && hull.lo[axis] == lo[axis] && hull.hi[axis] == hi[axis];
    if (!same && failures++ < 5)
      ADD_FAILURE() << what << ": rows [" << i0 << ", " << i1 << ") columns [" << j0 << ", " << j1
                    << "): hull finite " << hull.finite << " lo (" << hull.lo[0] << ", " << hull.lo[1] << ", "
                    << hull.lo[2] << ") hi (" << hull.hi[0] << ", " << hull.hi[1] << ", " << hull.hi[2]
                    << "), rays finite " << finite << " lo (" << lo[0] << ", " << lo[1] << ", " << lo[2] << ") hi ("
                    << hi[0] << ", " << hi[1] << ", " << hi[2] << ")";
  };
  for (int i0 = 0; i0 < height; i0 += 4)
    for (int j0 = 0; j0 < width; j0 += 4) check(i0, std::min(i0 + 4, height), j0, std::min(j0 + 4, width));
  std::uniform_int_distribution<int> row(0, height - 1), column(0, width - 1);
  for (int k = 0; k < 200; ++k) {
    const int i0 = row(random), j0 = column(random);
    check(i0, std::min(height, i0 + 1 + row(random) % 9), j0, std::min(width, j0 + 1 + column(random) % 9));
  }
}

TEST(RenderPipeline, BlockHullsAreTheHullsOfTheBlocksRays) {
  const Camera course = make_camera({0, 0, 5}, {0, 0, -1}, {0, 1, 0}, 3, 1.7777777778, 1);
  expect_block_hulls_are_the_rays_hulls(detail::make_ray_grid(course, 1920, 1080), 1920, 1080, "course camera");
  for_random_cameras(23, [](const Camera& camera, int width, int height, const std::string& what) {
    expect_block_hulls_are_the_rays_hulls(detail::make_ray_grid(camera, width, height), width, height, what);
  });
  // An axis-aligned camera, whose directions hold exact zeros of both signs, and grids
  // with a NaN, an infinity or an overflowing part.
  const Camera aligned = make_camera({0, 0, 0}, {0, 0, -1}, {0, 1, 0}, 1, 2, 2);
  expect_block_hulls_are_the_rays_hulls(detail::make_ray_grid(aligned, 8, 8), 8, 8, "axis-aligned camera");
  detail::RayGrid broken = detail::make_ray_grid(aligned, 16, 16);
  broken.column_part[5].x() = std::nan("");
  expect_block_hulls_are_the_rays_hulls(broken, 16, 16, "a NaN column");
  broken = detail::make_ray_grid(aligned, 16, 16);
  broken.column_part[0].y() = -INFINITY;
  expect_block_hulls_are_the_rays_hulls(broken, 16, 16, "an infinite column");
  broken = detail::make_ray_grid(aligned, 16, 16);
  broken.row_v[9] = std::nan("");
  expect_block_hulls_are_the_rays_hulls(broken, 16, 16, "a NaN row");
  broken = detail::make_ray_grid(aligned, 16, 16);
  broken.v = Vector3d(0, 1e308, 0), broken.column_part[3].y() = 1.7e308;
  expect_block_hulls_are_the_rays_hulls(broken, 16, 16, "an overflowing sum");
}

Scene scene_of(std::vector<Object> objects) {
  Scene scene;
  scene.camera = make_camera({0, 0, 5}, {0, 0.2, -1}, {0, 1, 0}, 1, 1.6, 0.9);
  scene.objects = std::move(objects);
  return scene;
}

// The fast path's images against the exhaustive loop's, with every pass and with some;
// the progress callback reaches the image's height on both.
void expect_same_images(const Scene& scene, const std::string& what) {
  for (const Passes passes : {Passes{}, Passes{false, true, false}, Passes{true, false, true}}) {
    RenderOptions options;
    options.width = 203, options.height = 117;  // blocks cut at the right and bottom edges
    options.passes = passes;
    std::atomic<int> most_rows = 0;
    options.rows_done = [&](int rows) {
      for (int seen = most_rows.load(); rows > seen && !most_rows.compare_exchange_weak(seen, rows);) {
      }
    };
    options.accelerator = Accelerator::bvh;
    const Images fast = render(scene, options);
    EXPECT_EQ(most_rows.load(), options.height) << what;
    most_rows = 0;
    options.accelerator = Accelerator::exhaustive;
    const Images exact = render(scene, options);
    EXPECT_EQ(most_rows.load(), options.height) << what;
    EXPECT_EQ(fast.id.pixels, exact.id.pixels) << what;
    EXPECT_EQ(fast.depth.pixels, exact.depth.pixels) << what;
    EXPECT_EQ(fast.normal.pixels, exact.normal.pixels) << what;
    EXPECT_EQ(fast.id.pixels.empty(), !passes.id) << what;
    EXPECT_EQ(fast.depth.pixels.empty(), !passes.depth) << what;
  }
}

TEST(RenderPipeline, ScenesWithoutBoxedPrimitivesRenderAsTheExhaustiveLoop) {
  expect_same_images(scene_of({}), "empty scene");
  const Plane floor{{0, -1, 0}, Vector3d(0, 1, 0)}, wall{{0, 0, -3}, Vector3d(0.1, 0, 1).normalized()};
  const Plane through_eye{{0, 0, 5}, Vector3d(1, 0, 0)}, behind{{0, 0, 9}, Vector3d(0, 0, 1)};
  const Plane other_side{{0, -1, 0}, Vector3d(0, -1, 0)};  // floor's plane, normal flipped: ties with floor
  expect_same_images(scene_of({floor}), "one plane");
  expect_same_images(scene_of({wall, floor, through_eye, behind}), "four planes");
  expect_same_images(scene_of({other_side, floor, wall}), "tied planes, the earlier first");
  expect_same_images(scene_of({floor, other_side, wall}), "tied planes, the other first");
  expect_same_images(scene_of({Mesh{}, wall, Mesh{}, floor}), "empty meshes and planes");
  // The tie between the two coincident planes goes to the lower object index.
  const Scene tied = scene_of({other_side, floor});
  const SceneBvh bvh = build_scene_bvh(tied);
  const BvhOrigin eye = make_bvh_origin(bvh, tied.camera.eye);
  const Ray down = viewing_ray(tied.camera, 99, 50, 100, 100);
  std::optional<Hit> hit;
  first_hits_bvh(tied, bvh, eye, std::span<const Ray>(&down, 1), 1.0, std::span<std::optional<Hit>>(&hit, 1));
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, 0);
  EXPECT_EQ(hit->normal, Vector3d(0, -1, 0));
}

TEST(RenderPipeline, EveryPixelIsWhatTheTextbookStepsGive) {
  // Planes, a sphere and triangles: many pixels sharing a normal, many not.
  Scene scene = scene_of({Plane{{0, -1, 0}, Vector3d(0, 1, 0)}, Sphere{{0.5, 0, 0}, 0.6},
                          Triangle{{Vector3d(-2, -1, -1), Vector3d(-0.5, 1, -1.5), Vector3d(-1.5, -0.5, 0.5)}},
                          Plane{{0, 0, -4}, Vector3d(0, 0.1, 1).normalized()}});  // x = 0 as the floor
  scene.objects.push_back(Triangle{{Vector3d(1, -0.5, 1), Vector3d(2, 0.5, 0), Vector3d(1.5, 1, 1)}});
  RenderOptions options;
  options.width = 161, options.height = 97;
  const Images images = render(scene, options);
  int hits = 0;
  for (int i = 0; i < options.height; ++i)
    for (int j = 0; j < options.width; ++j) {
      const auto pixel = static_cast<std::size_t>(i) * options.width + j;
      const Ray ray = viewing_ray(scene.camera, i, j, options.width, options.height);
      const auto hit = first_hit(scene, ray, 1.0);
      std::array<std::uint8_t, 3> id{0, 0, 0}, normal{0, 0, 0};
      std::uint8_t depth = 0;
      if (hit) {
        ++hits;
        id = id_colour(hit->object), normal = normal_colour(hit->normal);
        depth = depth_grey(scene.camera.focal_length, hit->t, ray.direction);
      }
      for (int c = 0; c < 3; ++c) {
        ASSERT_EQ(images.id.pixels[3 * pixel + c], id[c]) << i << ", " << j;
        ASSERT_EQ(images.normal.pixels[3 * pixel + c], normal[c]) << i << ", " << j;
      }
      ASSERT_EQ(images.depth.pixels[pixel], depth) << i << ", " << j;
    }
  EXPECT_GT(hits, options.width * options.height / 2);
}

}  // namespace
}  // namespace raycast
