#pragma once
// Limits on what input may ask for, checked before anything is allocated.

#include <cstdint>

namespace raycast {

// Defaults fit a 24 GB machine with room for the acceleration structure; the command
// line raises them with --max-triangles, --max-mesh-bytes (and --max-pixels for images).
struct LoadLimits {
  std::int64_t max_triangles = 50'000'000;     // per mesh
  std::int64_t max_mesh_bytes = 4LL << 30;     // per mesh file (4 GiB)
  int max_json_depth = 64;                     // nesting of the scene file
};

// Every coordinate and size in a scene or mesh is at most this large in magnitude, and
// every positive size (radius, focal length, image plane) at least min_positive_size:
// then no product the intersection tests form (up to four factors) overflows or
// underflows to zero, so no Inf or NaN can reach a hit or an image.
inline constexpr double max_coordinate = 1e60;
inline constexpr double min_positive_size = 1e-60;

}  // namespace raycast
