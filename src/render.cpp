#include "raycast/render.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "raycast/first_hit.h"

namespace raycast {

namespace {

// The course's colour map (ColorBrewer Set1), repeated by object index.
constexpr std::array<std::array<std::uint8_t, 3>, 9> colour_map{{{228, 26, 28},
                                                                 {55, 126, 184},
                                                                 {77, 175, 74},
                                                                 {152, 78, 163},
                                                                 {255, 127, 0},
                                                                 {255, 255, 51},
                                                                 {166, 86, 40},
                                                                 {247, 129, 191},
                                                                 {153, 153, 153}}};

std::uint8_t to_byte(double value) {
  return static_cast<std::uint8_t>(std::clamp(std::floor(255 * value), 0.0, 255.0));
}

Image make_image(int width, int height, int channels) {
  Image image{width, height, channels, {}};
  image.pixels.assign(static_cast<std::size_t>(width) * height * channels, 0);
  return image;
}

}  // namespace

std::array<std::uint8_t, 3> id_colour(int object) { return colour_map[object % 9]; }

std::uint8_t depth_grey(double focal_length, double t, const Eigen::Vector3d& direction) {
  return to_byte(std::min(1.0, focal_length / (t * direction.norm())));
}

std::array<std::uint8_t, 3> normal_colour(const Eigen::Vector3d& normal) {
  return {to_byte(normal.x() / 2 + 0.5), to_byte(normal.y() / 2 + 0.5),
          to_byte(normal.z() / 2 + 0.5)};
}

Images render(const Scene& scene, const RenderOptions& options) {
  const int width = options.width, height = options.height;
  if (width <= 0 || height <= 0) throw std::invalid_argument("image size must be positive");

  Images images;
  if (options.passes.id) images.id = make_image(width, height, 3);
  if (options.passes.depth) images.depth = make_image(width, height, 1);
  if (options.passes.normal) images.normal = make_image(width, height, 3);

  // Each pixel is written by exactly one task, so the images do not depend on how
  // the rows are shared among threads.
  tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& rows) {
    for (int i = rows.begin(); i != rows.end(); ++i) {
      for (int j = 0; j < width; ++j) {
        const Ray ray = viewing_ray(scene.camera, i, j, width, height);
        const auto hit = first_hit(scene, ray, 1.0);
        if (!hit) continue;  // background stays black
        const std::size_t pixel = static_cast<std::size_t>(i) * width + j;
        if (options.passes.id) std::ranges::copy(id_colour(hit->object), &images.id.pixels[3 * pixel]);
        if (options.passes.depth)
          images.depth.pixels[pixel] = depth_grey(scene.camera.focal_length, hit->t, ray.direction);
        if (options.passes.normal)
          std::ranges::copy(normal_colour(hit->normal), &images.normal.pixels[3 * pixel]);
      }
    }
  });
  return images;
}

}  // namespace raycast
