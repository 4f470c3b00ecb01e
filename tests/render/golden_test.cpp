// Golden images: every course scene at 640x360 must equal the reference images pixel
// for pixel. The references come from an independent implementation that matches the
// course's own images exactly (../shared/seed-scenes/README.md).

#include <gtest/gtest.h>

#include "raycast/render.h"
#include "raycast/scene_io.h"
#include "support/test_support.h"

namespace raycast {
namespace {

namespace fs = std::filesystem;

// The number of pixels where two images differ (any channel), and the first of them.
struct ImageDifference {
  long long pixels = 0;
  int first_row = -1, first_column = -1;
};

ImageDifference compare_images(const Image& expected, const Image& actual) {
  ImageDifference difference;
  for (int i = 0; i < expected.height; ++i) {
    for (int j = 0; j < expected.width; ++j) {
      const std::size_t start = (static_cast<std::size_t>(i) * expected.width + j) * expected.channels;
      if (!std::equal(&expected.pixels[start], &expected.pixels[start + expected.channels],
                      &actual.pixels[start])) {
        if (difference.pixels++ == 0) difference.first_row = i, difference.first_column = j;
      }
    }
  }
  return difference;
}

class GoldenImage : public ::testing::TestWithParam<std::string> {};

TEST_P(GoldenImage, MatchesReferencePixelForPixel) {
  const auto seeds = testing::seed_scenes_folder();
  if (!seeds) GTEST_SKIP() << "../shared/seed-scenes is absent";
  const std::string name = GetParam();
  const Scene scene = load_scene(*seeds / "data" / (name + ".json"));
  const Images images = render(scene, RenderOptions{});

  const std::pair<const char*, const Image*> passes[] = {
      {"id", &images.id}, {"depth", &images.depth}, {"normal", &images.normal}};
  for (const auto& [pass, image] : passes) {
    const Image expected = testing::read_png(*seeds / "expected" / name / (std::string(pass) + ".png"));
    ASSERT_EQ(expected.width, image->width) << pass;
    ASSERT_EQ(expected.height, image->height) << pass;
    ASSERT_EQ(expected.channels, image->channels) << pass;
    const ImageDifference difference = compare_images(expected, *image);
    EXPECT_EQ(difference.pixels, 0) << name << " " << pass << ": first differing pixel at row "
                                    << difference.first_row << ", column " << difference.first_column;
  }
}

INSTANTIATE_TEST_SUITE_P(CourseScenes, GoldenImage,
                         ::testing::Values("triangle", "sphere-and-plane", "two-spheres-and-plane",
                                           "inside-a-sphere", "sphere-packing", "bunny"),
                         [](const auto& info) {
                           std::string name = info.param;
                           std::replace(name.begin(), name.end(), '-', '_');
                           return name;
                         });

}  // namespace
}  // namespace raycast
