#include "raycast/render.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "bvh/bvh_traverse_kernel.h"
#include "ray_grid.h"
#include "raycast/bvh.h"
#include "raycast/first_hit.h"
#include "raycast/triangle.h"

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

// floor(255 value) clamped to [0, 255], as the course writes it. Clamping first and
// then truncating gives the same byte for every number (truncation is floor on
// [0, 255]), without the library call that std::floor is on baseline x86-64.
std::uint8_t to_byte(double value) {
  return static_cast<std::uint8_t>(std::clamp(255 * value, 0.0, 255.0));
}

Image make_image(int width, int height, int channels) {
  Image image{width, height, channels, {}};
  image.pixels.assign(static_cast<std::size_t>(width) * height * channels, 0);
  return image;
}

// The images options asks for, black.
Images make_images(const RenderOptions& options) {
  Images images;
  if (options.passes.id) images.id = make_image(options.width, options.height, 3);
  if (options.passes.depth) images.depth = make_image(options.width, options.height, 1);
  if (options.passes.normal) images.normal = make_image(options.width, options.height, 3);
  return images;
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

std::array<std::uint8_t, 3> cross_normal_colour(const Eigen::Vector3d& cross) {
  // The estimate x~ = n * (1 / sqrt(n . n)) against the exact x = n / (sqrt(z) w) of
  // stableNormalized (w = max |n_i|, z = |n / w|^2), both from the same n; u = 2^-53 and nu
  // the real n / |n|. x_i = nu_i (1 + e) with |e| <= 6u (three roundings in z, one each in
  // the square root, the product and the division), x~_i = nu_i (1 + e~) with |e~| <= 4.5u
  // (three in n . n, then the square root, the reciprocal and the product), so
  // |x~_i - x_i| <= 10.5u. (n . n is kept in [2^-900, 2^900]: nothing overflows, and what
  // underflows, a square or a quotient of a component far below the largest, moves any
  // result by less than 2^-170 of the largest term.) A channel's y = 255 (x / 2 + 1/2) takes
  // two more roundings of at most 2^-45 each (y <= 255; x / 2 is exact, or off by 2^-1075
  // below 2^-1021), so y~ and the exact y differ by at most 127.5 * 10.5u + 4 * 2^-45, below
  // 2^-41. Where y~ lies more than 2^-32 from every integer and inside (0, 255), both
  // truncate to the same byte and the clamp does nothing; anywhere else the exact path
  // decides (the tests aim cross products at every byte's edges).
  constexpr double margin = 0x1p-32;
  const auto exact = [&] { return normal_colour(cross.stableNormalized()); };
  const double squared = cross.squaredNorm();
  if (!(squared >= 0x1p-900 && squared <= 0x1p900)) return exact();
  const double inverse = 1 / std::sqrt(squared);
  std::array<std::uint8_t, 3> colour;
  for (int axis = 0; axis < 3; ++axis) {
    const double y = 255 * (cross[axis] * inverse / 2 + 0.5);
    if (!(y > margin && y < 255 - margin)) return exact();
    const int below = static_cast<int>(y);  // truncation is floor for y > 0
    if (y - below < margin || below + 1 - y < margin) return exact();
    colour[static_cast<std::size_t>(axis)] = static_cast<std::uint8_t>(below);
  }
  return colour;
}

namespace {

// The pixels of a block, traced together: 4 x 4 (fewer at the image's right and bottom edges).
constexpr int block_width = 4, block_height = 4, block_pixels = block_width * block_height;

// One block's pixels: their viewing rays (viewing_ray's bits) and their places in the
// images; rows [i0, i1) and columns [j0, j1).
struct Block {
  std::array<Ray, block_pixels> rays;
  std::array<std::size_t, block_pixels> pixels;
  int n = 0;
  int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
};

// Calls trace(block) on every block of the image, where each task makes its own trace
// with make_trace() (its caches are its own). Each pixel is written by exactly one task,
// so the images do not depend on how the work is shared among threads. Pixels go in
// blocks (bands of block_height rows): neighbouring rays, which the BVH traces together.
// grid is the image's (make_ray_grid of options' size).
template <typename MakeTrace>
void for_each_block(const detail::RayGrid& grid, const RenderOptions& options, const MakeTrace& make_trace) {
  const int width = options.width, height = options.height;
  const int bands = (height + block_height - 1) / block_height;
  std::atomic<int> rows_finished = 0;
  tbb::parallel_for(tbb::blocked_range<int>(0, bands), [&](const tbb::blocked_range<int>& range) {
    auto trace = make_trace();
    Block block;
    for (int band = range.begin(); band != range.end(); ++band) {
      block.i0 = block_height * band;
      block.i1 = std::min(block_height * (band + 1), height);
      for (int j0 = 0; j0 < width; j0 += block_width) {
        block.n = 0;
        block.j0 = j0;
        block.j1 = std::min(j0 + block_width, width);
        for (int i = block.i0; i < block.i1; ++i)
          for (int j = block.j0; j < block.j1; ++j) {
            block.rays[block.n] = detail::grid_ray(grid, i, j);  // viewing_ray's bits
            block.pixels[block.n++] = static_cast<std::size_t>(i) * width + j;
          }
        trace(block);
      }
      if (options.rows_done)
        options.rows_done(rows_finished += std::min(block_height, height - block_height * band));
    }
  });
}

// Writes one hit's bytes into the images asked for.
struct PixelWriter {
  Images& images;
  Passes passes;
  double focal_length;

  void write(std::size_t pixel, const std::array<std::uint8_t, 3>& id, double t, const Eigen::Vector3d& direction,
             const std::array<std::uint8_t, 3>& normal) const {
    if (passes.id) std::ranges::copy(id, &images.id.pixels[3 * pixel]);
    if (passes.depth) images.depth.pixels[pixel] = depth_grey(focal_length, t, direction);
    if (passes.normal) std::ranges::copy(normal, &images.normal.pixels[3 * pixel]);
  }
};

// Neighbouring pixels often share a normal (planes, flat triangles): the colour of the
// last normal is kept for the next one with the same bits.
class NormalColours {
 public:
  const std::array<std::uint8_t, 3>& of(const Eigen::Vector3d& normal) {
    if (!have_last_ || std::memcmp(normal.data(), last_normal_.data(), sizeof(double) * 3) != 0) {
      have_last_ = true;
      last_normal_ = normal;
      last_colour_ = normal_colour(normal);
    }
    return last_colour_;
  }

 private:
  bool have_last_ = false;
  Eigen::Vector3d last_normal_;
  std::array<std::uint8_t, 3> last_colour_{};
};

void check_size(const RenderOptions& options) {
  if (options.width <= 0 || options.height <= 0) throw std::invalid_argument("image size must be positive");
}

// The exact reference path: first_hit for every pixel's viewing ray.
Images render_exhaustive(const Scene& scene, const RenderOptions& options) {
  check_size(options);
  Images images = make_images(options);
  const PixelWriter writer{images, options.passes, scene.camera.focal_length};
  for_each_block(detail::make_ray_grid(scene.camera, options.width, options.height), options, [&] {
    return [&, normal_colours = NormalColours{}](const Block& block) mutable {
      for (int k = 0; k < block.n; ++k) {
        const std::optional<Hit> hit = first_hit(scene, block.rays[k], 1.0);
        if (!hit) continue;  // background stays black
        writer.write(block.pixels[k], id_colour(hit->object), hit->t, block.rays[k].direction,
                     options.passes.normal ? normal_colours.of(hit->normal) : std::array<std::uint8_t, 3>{});
      }
    };
  });
  return images;
}

// What a pixel's colours need from its object: the id colour, and for a plane, whose
// normal is the same at every point, the normal colour too.
struct ObjectColours {
  std::array<std::uint8_t, 3> id{};
  bool plane = false;
  std::array<std::uint8_t, 3> plane_normal{};
};

// The fast path: each block's searches through the tree together (intersect_scene_bvh
// from the eye), then the pixels. A normal is worked out only where a pixel's triangle
// differs from the previous pixel's (the same triangle has the same normal bits); each
// object's id colour, and each plane's normal colour, once.
Images render_bvh(const Scene& scene, const SceneBvh& bvh, const BvhOrigin& eye, const Camera& camera,
                  const RenderOptions& options) {
  check_size(options);
  Images images = make_images(options);
  const PixelWriter writer{images, options.passes, camera.focal_length};
  std::vector<ObjectColours> object_colours(scene.objects.size());
  for (std::size_t k = 0; k < object_colours.size(); ++k) {
    object_colours[k].id = id_colour(static_cast<int>(k));
    if (const auto* plane = std::get_if<Plane>(&scene.objects[k]))
      object_colours[k].plane = true, object_colours[k].plane_normal = normal_colour(plane->normal);
  }
  // The hulls of each block column's column parts and each band's row products, for the
  // bundle cull (block_hull).
  const detail::RayGrid grid = detail::make_ray_grid(camera, options.width, options.height);
  std::vector<detail::PartHull> column_hulls, row_hulls;
  for (int j0 = 0; j0 < options.width; j0 += block_width)
    column_hulls.push_back(detail::column_hull(grid, j0, std::min(j0 + block_width, options.width)));
  for (int i0 = 0; i0 < options.height; i0 += block_height)
    row_hulls.push_back(detail::row_hull(grid, i0, std::min(i0 + block_height, options.height)));
  for_each_block(grid, options, [&] {
    // Each task's own: the block's searches, and the last normals' colours.
    struct Trace {
      std::array<std::optional<PreliminaryHit>, block_pixels> found;
      std::array<BvhTriangleRef, block_pixels> refs;
      NormalColours normal_colours;
      BvhTriangleRef last_ref;  // the last triangle of the tree whose colour was worked out
      std::array<std::uint8_t, 3> last_ref_colour{};
    };
    return [&, trace = Trace{}](const Block& block) mutable {
      if (block.n == block_pixels) {
        // A whole block: every ray starts at the eye (the grid's), and the bundle cull
        // takes the directions' hull from the grid's rows and columns.
        const detail::DirectionHull hull = detail::block_hull(column_hulls[static_cast<std::size_t>(block.j0 / block_width)],
                                                              row_hulls[static_cast<std::size_t>(block.i0 / block_height)]);
        detail::intersect_viewing_block(bvh, eye, block.rays.data(), hull, 1.0, trace.found.data(), trace.refs.data());
      } else {
        const std::span<const Ray> rays(block.rays.data(), static_cast<std::size_t>(block.n));
        intersect_scene_bvh(bvh, eye, rays, 1.0, trace.found, trace.refs);
      }
      for (int k = 0; k < block.n; ++k) {
        if (!trace.found[k]) continue;  // background stays black
        const PreliminaryHit& hit = *trace.found[k];
        const ObjectColours& colours = object_colours[static_cast<std::size_t>(hit.object)];
        std::array<std::uint8_t, 3> normal{};
        if (options.passes.normal) {
          const BvhTriangleRef ref = trace.refs[k];
          if (colours.plane) {
            normal = colours.plane_normal;
          } else if (ref.packet == nullptr) {
            normal = trace.normal_colours.of(hit_normal(scene, bvh, block.rays[k], hit, ref));
          } else if (ref == trace.last_ref) {
            normal = trace.last_ref_colour;
          } else {
            // A tree triangle: its colour from its cross product (the packet's corners in
            // the listed order), without normalising it where the bytes are clear.
            const auto corners = listed_corners(bvh, ref);
            normal = cross_normal_colour(triangle_cross(corners[0], corners[1], corners[2]));
            trace.last_ref = ref, trace.last_ref_colour = normal;
          }
        }
        writer.write(block.pixels[k], colours.id, hit.t, block.rays[k].direction, normal);
      }
    };
  });
  return images;
}

// A scene with nothing in its tree (only planes, or nothing at all): each pixel's viewing
// ray (the grid's bits) against the planes exactly as first_hits_bvh tests them
// (detail::nearest_plane, min_t 1), row by row, each plane's colours worked out once: no
// blocks of rays, no hit records. The same images as render_bvh's (a test checks).
Images render_planes_only(const SceneBvh& bvh, const BvhOrigin& eye, const Camera& camera, const RenderOptions& options) {
  check_size(options);
  const int width = options.width, height = options.height;
  Images images = make_images(options);
  std::vector<std::array<std::uint8_t, 3>> plane_id(bvh.planes.size()), plane_normal(bvh.planes.size());
  for (std::size_t p = 0; p < bvh.planes.size(); ++p) {
    plane_id[p] = id_colour(bvh.planes[p].object);
    plane_normal[p] = normal_colour(bvh.planes[p].plane.normal);
  }
  const detail::RayGrid grid = detail::make_ray_grid(camera, width, height);
  std::atomic<int> rows_finished = 0;
  tbb::parallel_for(tbb::blocked_range<int>(0, height, block_height), [&](const tbb::blocked_range<int>& rows) {
    for (int i = rows.begin(); i != rows.end(); ++i)
      for (int j = 0; j < width; ++j) {
        const Ray ray = detail::grid_ray(grid, i, j);  // viewing_ray's bits, from the eye
        double t = 0;
        const std::size_t p = detail::nearest_plane(bvh, eye, ray, true, 1.0, t);
        if (p == bvh.planes.size()) continue;  // background stays black
        const std::size_t pixel = static_cast<std::size_t>(i) * width + j;
        if (options.passes.id) std::ranges::copy(plane_id[p], &images.id.pixels[3 * pixel]);
        if (options.passes.depth) images.depth.pixels[pixel] = depth_grey(camera.focal_length, t, ray.direction);
        if (options.passes.normal) std::ranges::copy(plane_normal[p], &images.normal.pixels[3 * pixel]);
      }
    if (options.rows_done) options.rows_done(rows_finished += static_cast<int>(rows.size()));
  });
  return images;
}

double milliseconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

Images render(const Scene& scene, const SceneBvh& bvh, const Camera& camera, const RenderOptions& options) {
  // A block's pixels go through the tree together (same answers, fewer fetches);
  // what depends only on the eye, which all viewing rays share, is computed once.
  const BvhOrigin eye = make_bvh_origin(bvh, camera.eye);
  if (bvh.nodes.empty() && bvh.loose.empty()) return render_planes_only(bvh, eye, camera, options);
  return render_bvh(scene, bvh, eye, camera, options);
}

Images render(const Scene& scene, const SceneBvh& bvh, const RenderOptions& options) {
  return render(scene, bvh, scene.camera, options);
}

Images render(const Scene& scene, const RenderOptions& options, RenderStats& stats) {
  if (options.width <= 0 || options.height <= 0) throw std::invalid_argument("image size must be positive");
  stats = {};
  if (options.accelerator == Accelerator::exhaustive) {
    const auto start = std::chrono::steady_clock::now();
    Images images = render_exhaustive(scene, options);
    stats.render_ms = milliseconds_since(start);
    return images;
  }
  const auto build_start = std::chrono::steady_clock::now();
  const SceneBvh bvh = build_scene_bvh(scene);
  stats.build_ms = milliseconds_since(build_start);
  const auto render_start = std::chrono::steady_clock::now();
  Images images = render(scene, bvh, options);
  stats.render_ms = milliseconds_since(render_start);
  return images;
}

Images render(const Scene& scene, const RenderOptions& options) {
  RenderStats stats;
  return render(scene, options, stats);
}

}  // namespace raycast
