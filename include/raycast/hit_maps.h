#pragma once
// The float data behind the images: per-pixel arrays of what each viewing ray hit,
// for the float passes of the command (NPY, OpenEXR) and for anyone who wants the
// numbers rather than the false colours.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "raycast/camera.h"
#include "raycast/render.h"
#include "raycast/scene.h"

namespace raycast {

struct SceneBvh;

// Which arrays cast_hit_maps() fills; an array not asked for stays empty.
struct HitPasses {
  bool t = true;              // ray parameter (float64); +inf on a miss
  bool distance = true;       // t |direction|, the distance along the unit direction (float32); +inf on a miss
  bool object = true;         // object index (int32); -1 on a miss
  bool primitive = true;      // triangle index within a mesh, 0 for other objects (int32); -1 on a miss
  bool position = true;       // eye + t direction (float64 x 3); NaN on a miss
  bool normal_vector = true;  // unit surface normal (float32 x 3); NaN on a miss
};

// Per-pixel hit data of a width x height image, row-major from the top row; the
// 3-vectors are stored x, y, z per pixel. Pixel (i, j) is element i * width + j.
struct HitMaps {
  int width = 0;
  int height = 0;
  std::vector<double> t;
  std::vector<float> distance;
  std::vector<std::int32_t> object;
  std::vector<std::int32_t> primitive;
  std::vector<double> position;
  std::vector<float> normal_vector;
};

// Casts the viewing ray of every pixel of a width x height image through camera
// (min_t = 1) with the fast path (bvh built from scene, rays in 4 x 4 blocks), and
// fills the arrays asked for from each pixel's first hit: exactly the hits render()
// draws. Throws std::invalid_argument when the size is not positive.
HitMaps cast_hit_maps(const Scene& scene, const SceneBvh& bvh, const Camera& camera, int width, int height,
                      const HitPasses& passes = {}, const RowsDone& rows_done = {});

// The same through the exact reference path (first_hit for every pixel, no BVH):
// the same arrays, bit for bit, much slower.
HitMaps cast_hit_maps(const Scene& scene, const Camera& camera, int width, int height, const HitPasses& passes = {},
                      const RowsDone& rows_done = {});

}  // namespace raycast
