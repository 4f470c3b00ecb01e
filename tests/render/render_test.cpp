// Rendering: false-colour conventions, whole images, thread-count independence, writers.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <fstream>

#include <tbb/global_control.h>

#include "raycast/error.h"
#include "raycast/image_io.h"
#include "raycast/mesh_gen.h"
#include "raycast/render.h"
#include "raycast/triangle.h"
#include "support/test_support.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

Scene facing_camera(std::vector<Object> objects) {
  Scene scene;
  scene.camera = make_camera({0, 0, 5}, {0, 0, -1}, {0, 1, 0}, 2, 16.0 / 9, 1);
  scene.objects = std::move(objects);
  return scene;
}

TEST(Conventions, IdColoursRepeatEveryNineObjects) {
  EXPECT_EQ(id_colour(0), (std::array<std::uint8_t, 3>{228, 26, 28}));
  EXPECT_EQ(id_colour(8), (std::array<std::uint8_t, 3>{153, 153, 153}));
  EXPECT_EQ(id_colour(9), id_colour(0));
  EXPECT_EQ(id_colour(13), (std::array<std::uint8_t, 3>{255, 127, 0}));
}

TEST(Conventions, DepthIsFocalLengthOverDistanceFloored) {
  const Vector3d direction(0, 0, -2);
  EXPECT_EQ(depth_grey(2, 1, direction), 255);   // on the image plane
  EXPECT_EQ(depth_grey(2, 0.5, direction), 255); // clamped to 1
  EXPECT_EQ(depth_grey(2, 2, direction), 127);   // 255 / 2 = 127.5 -> 127
  EXPECT_EQ(depth_grey(2, 3, direction), 85);    // 255 / 3 = 85
  EXPECT_EQ(depth_grey(2, 1e9, direction), 0);
}

TEST(Conventions, NormalIsHalfPlusHalfFloored) {
  EXPECT_EQ(normal_colour(Vector3d(0, 0, 1)), (std::array<std::uint8_t, 3>{127, 127, 255}));
  EXPECT_EQ(normal_colour(Vector3d(-1, 0, 0)), (std::array<std::uint8_t, 3>{0, 127, 127}));
  const double s = std::sqrt(0.5);
  EXPECT_EQ(normal_colour(Vector3d(s, -s, 0)), (std::array<std::uint8_t, 3>{217, 37, 127}));
}

// The course's byte, floor(255 x) clamped to [0, 255], written out as the course has it.
std::uint8_t course_byte(double x) { return static_cast<std::uint8_t>(std::clamp(std::floor(255 * x), 0.0, 255.0)); }

TEST(Conventions, BytesAreTheCoursesFloorOnEveryValue) {
  // The writer clamps and truncates (no floor call): the same byte for every value,
  // checked on random normals, depths, and values next to every byte's edges.
  std::mt19937_64 random(317);
  std::uniform_real_distribution<double> unit(-1, 1), far(1, 1e6);
  for (int k = 0; k < 200'000; ++k) {
    const Vector3d normal = Vector3d(unit(random), unit(random), unit(random)).normalized();
    const std::array<std::uint8_t, 3> expected = {course_byte(normal.x() / 2 + 0.5), course_byte(normal.y() / 2 + 0.5),
                                                  course_byte(normal.z() / 2 + 0.5)};
    ASSERT_EQ(normal_colour(normal), expected) << normal.transpose();
    const Vector3d direction(unit(random), unit(random), -1);
    const double t = k % 2 ? far(random) : 1 + 1e-3 * far(random) / 1e6, focal = 1 + unit(random) * 0.5;
    ASSERT_EQ(depth_grey(focal, t, direction), course_byte(std::min(1.0, focal / (t * direction.norm()))));
  }
  for (int byte = 0; byte <= 256; ++byte)
    for (const double x : {byte / 255.0, std::nextafter(byte / 255.0, 0.0), std::nextafter(byte / 255.0, 2.0)}) {
      // normal_colour maps n to n / 2 + 1/2: reach x through n = 2 x - 1 (exact scaling by 2).
      const double n = 2 * x - 1;
      ASSERT_EQ(normal_colour(Vector3d(n, 0, 0))[0], course_byte(n / 2 + 0.5)) << x;
      ASSERT_EQ(normal_colour(Vector3d(-1 - x, 0, 0))[0], course_byte((-1 - x) / 2 + 0.5)) << x;  // below 0
    }
}

// cross_normal_colour against normal_colour of the normalised cross product (what
// triangle_normal gives), on random triangles of every size, on cross products aimed at
// every byte's edges (where the estimate must hand over to the exact path), and on ones
// too small, too large or zero for the estimate.
TEST(Conventions, CrossNormalColourIsTheNormalisedCrossProductsColour) {
  std::mt19937_64 random(318);
  std::uniform_real_distribution<double> unit(-1, 1), exponent(-300, 300), nudge(-64, 64);
  int checked = 0;
  const auto expect_same = [&](const Vector3d& cross) {
    ++checked;
    ASSERT_EQ(cross_normal_colour(cross), normal_colour(cross.stableNormalized())) << cross.transpose();
  };
  for (int k = 0; k < 300'000; ++k) {
    const Vector3d a(unit(random), unit(random), unit(random)), b(unit(random), unit(random), unit(random)),
        c(unit(random), unit(random), unit(random));
    const double scale = std::pow(2.0, exponent(random)) * (1 + unit(random) / 3);
    expect_same(triangle_cross(scale * a, scale * b, scale * c));
  }
  // A first component whose normalised value lands within a few ulps of an edge
  // 2 byte / 255 - 1 (y = 255 (x / 2 + 1/2) an integer), the others random.
  for (int byte = 0; byte <= 255; ++byte)
    for (int k = 0; k < 200; ++k) {
      const double x = 2.0 * byte / 255 - 1 + nudge(random) * 0x1p-53;
      const double rest = std::sqrt(std::max(0.0, 1 - x * x)), angle = 3.14159 * unit(random);
      const double scale = std::pow(2.0, exponent(random) / 3) * (1 + unit(random) / 3);
      expect_same(scale * Vector3d(x, rest * std::cos(angle), rest * std::sin(angle)));
      expect_same(scale * Vector3d(rest * std::sin(angle), x, rest * std::cos(angle)));
    }
  for (const Vector3d& cross :
       {Vector3d(0, 0, 0), Vector3d(1e-300, 0, 0), Vector3d(0, 1e-300, 2e-300), Vector3d(1e200, -1e200, 3e199),
        Vector3d(0, 0, 1), Vector3d(0, -1, 0), Vector3d(1, 1, 1), Vector3d(1e-5, 1e-5, 1e-5),
        Vector3d(1, 1e-320, 0)})
    expect_same(cross);
  EXPECT_GT(checked, 400'000);
}

TEST(Render, EmptySceneIsBlack) {
  const Images images = render(facing_camera({}), RenderOptions{32, 18, {}});
  for (const Image* image : {&images.id, &images.depth, &images.normal}) {
    ASSERT_EQ(image->pixels.size(), 32u * 18 * image->channels);
    EXPECT_TRUE(std::all_of(image->pixels.begin(), image->pixels.end(), [](auto p) { return p == 0; }));
  }
}

TEST(Render, EveryPixelIncludingTheLastIsWritten) {
  // A wall behind everything: every pixel is hit, the last one too.
  const Images images = render(facing_camera({Plane{{0, 0, -1}, {0, 0, 1}}}), RenderOptions{33, 17, {}});
  const auto& id = images.id.pixels;
  ASSERT_EQ(id.size(), 33u * 17 * 3);
  for (std::size_t k = 0; k < id.size(); k += 3) ASSERT_EQ(id[k], 228) << "pixel " << k / 3;
  EXPECT_EQ(images.normal.pixels.back(), 255);
  EXPECT_GT(images.depth.pixels.back(), 0);
}

TEST(Render, BackgroundIsBlackAndHitsAreColoured) {
  const Images images = render(facing_camera({Sphere{{0, 0, 0}, 0.5}}), RenderOptions{64, 36, {}});
  const std::size_t corner = 0, centre = 18 * 64 + 32;
  EXPECT_EQ(images.id.pixels[3 * corner], 0);
  EXPECT_EQ(images.depth.pixels[corner], 0);
  EXPECT_EQ(images.id.pixels[3 * centre], 228);
  EXPECT_GT(images.depth.pixels[centre], 0);
  EXPECT_GT(images.normal.pixels[3 * centre + 2], 250);  // facing the camera: n ~ (0, 0, 1)
}

TEST(Render, OnlyRequestedPassesAreMade) {
  const Images images = render(facing_camera({Sphere{{0, 0, 0}, 0.5}}), RenderOptions{8, 8, {true, false, false}});
  EXPECT_EQ(images.id.pixels.size(), 8u * 8 * 3);
  EXPECT_TRUE(images.depth.pixels.empty());
  EXPECT_TRUE(images.normal.pixels.empty());
}

TEST(Render, OutputDoesNotDependOnThreadCount) {
  Scene scene = facing_camera({make_torus_knot(2, 3, 1, 0.2, 60, 8), Sphere{{1, 0, 0}, 0.4},
                               Plane{{0, -1, 0}, {0, 1, 0}}});
  Images one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = render(scene, RenderOptions{96, 54, {}});
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = render(scene, RenderOptions{96, 54, {}});
  }
  EXPECT_EQ(one.id.pixels, two.id.pixels);
  EXPECT_EQ(one.depth.pixels, two.depth.pixels);
  EXPECT_EQ(one.normal.pixels, two.normal.pixels);
}

TEST(ImageWriter, PpmIsCourseFormatWithEveryPixel) {
  Image rgb{3, 2, 3, {}};
  for (int k = 0; k < 18; ++k) rgb.pixels.push_back(static_cast<std::uint8_t>(10 + k));
  const auto bytes = encode_image(rgb, ImageFormat::ppm);
  const std::string header = "P6\n3 2\n255\n";
  ASSERT_EQ(bytes.size(), header.size() + 18);
  EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + header.size()), header);
  EXPECT_EQ(bytes.back(), 27);  // the last pixel's last channel is there

  Image grey{2, 2, 1, {1, 2, 3, 4}};
  const auto grey_bytes = encode_image(grey, ImageFormat::ppm);
  EXPECT_EQ(std::string(grey_bytes.begin(), grey_bytes.begin() + 10), "P5\n2 2\n255");
  EXPECT_EQ(grey_bytes.back(), 4);
}

TEST(ImageWriter, PngRoundTripsEveryPixel) {
  testing::TemporaryFolder folder;
  Image rgb{5, 3, 3, {}};
  for (int k = 0; k < 45; ++k) rgb.pixels.push_back(static_cast<std::uint8_t>(k * 5));
  const auto path = folder.path() / "x.png";
  write_images_atomically({{path, &rgb}}, ImageFormat::png);
  const Image back = testing::read_png(path);
  EXPECT_EQ(back.width, 5);
  EXPECT_EQ(back.height, 3);
  EXPECT_EQ(back.channels, 3);
  EXPECT_EQ(back.pixels, rgb.pixels);
  EXPECT_EQ(testing::list_files(folder.path()), std::vector<std::string>{"x.png"});  // no temporaries left
}

TEST(ImageWriter, FailedWriteLeavesNothingAndKeepsOldFiles) {
  testing::TemporaryFolder folder;
  const auto old_file = folder.write("id.png", "old");
  Image rgb{1, 1, 3, {1, 2, 3}};
  // The second target's folder does not exist: nothing may be renamed into place.
  EXPECT_THROW(write_images_atomically({{old_file, &rgb}, {folder.path() / "missing" / "depth.png", &rgb}},
                                       ImageFormat::png),
               InputError);
  EXPECT_EQ(testing::list_files(folder.path()), std::vector<std::string>{"id.png"});
  std::ifstream in(old_file);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text, "old");
}

}  // namespace
}  // namespace raycast
