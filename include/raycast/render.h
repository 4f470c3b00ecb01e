#pragma once
// Rendering: one viewing ray per pixel, and the three false-colour images of the course.

#include <array>
#include <cstdint>
#include <functional>
#include <vector>

#include "raycast/hit.h"
#include "raycast/scene.h"

namespace raycast {

// An 8-bit image, row-major from the top row, `channels` bytes per pixel (1 grey, 3 RGB).
struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<std::uint8_t> pixels;
};

// Which images to make.
struct Passes {
  bool id = true;
  bool depth = true;
  bool normal = true;
};

// The images of one render; an image not asked for stays empty.
struct Images {
  Image id;
  Image depth;
  Image normal;
};

// Which first-hit search render() uses; both give the same images, bit for bit.
enum class Accelerator {
  bvh,         // the fast path: build_scene_bvh once, then intersect_scene_bvh per pixel
  exhaustive,  // the exact reference path: first_hit over every object
};

// Called from worker threads with the number of image rows finished so far (it only
// grows), for progress reports; it must be thread-safe and cheap.
using RowsDone = std::function<void(int rows_done)>;

// How to render.
struct RenderOptions {
  int width = 640;
  int height = 360;
  Passes passes;
  Accelerator accelerator = Accelerator::bvh;
  RowsDone rows_done{};  // progress reports; none when empty
};

// Where the time of one render() went.
struct RenderStats {
  double build_ms = 0;   // building the acceleration structure (0 for exhaustive)
  double render_ms = 0;  // casting the rays and writing the pixels
};

struct SceneBvh;

// The id colour of object index k: colour_map[k mod 9].
std::array<std::uint8_t, 3> id_colour(int object);

// The depth grey of a hit: floor(255 * min(1, focal_length / (t |direction|))).
std::uint8_t depth_grey(double focal_length, double t, const Eigen::Vector3d& direction);

// The normal colour of a unit normal: floor(255 * (n / 2 + 1/2)) per channel.
std::array<std::uint8_t, 3> normal_colour(const Eigen::Vector3d& normal);

// normal_colour(cross.stableNormalized()), the colour of a triangle whose cross product
// (triangle_cross) is cross, bit for bit, mostly without stableNormalized's six divisions
// (an estimate with a proven error bound, the exact path where the bound cannot decide).
std::array<std::uint8_t, 3> cross_normal_colour(const Eigen::Vector3d& cross);

// The largest image, in pixels, that render() accepts unless told otherwise.
inline constexpr long long default_max_pixels = 1LL << 28;

// Renders the scene: for each pixel, the first hit with min_t = 1 of its viewing ray,
// written into the images asked for (black where nothing is hit). Rows are cast in
// parallel; the result does not depend on the number of threads.
Images render(const Scene& scene, const RenderOptions& options);

// The same, also reporting the build and render times.
Images render(const Scene& scene, const RenderOptions& options, RenderStats& stats);

// The same with a BVH already built for this scene (options.accelerator is ignored),
// so that repeated renders of one scene build it once.
Images render(const Scene& scene, const SceneBvh& bvh, const RenderOptions& options);

// The same through another camera than the scene's (the views of an orbit, a viewer's
// camera), so that one BVH serves every view.
Images render(const Scene& scene, const SceneBvh& bvh, const Camera& camera, const RenderOptions& options);

}  // namespace raycast
