#pragma once
// Helpers shared by the tests: where the course scenes are, reading PNGs, running the command.

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "raycast/hit.h"
#include "raycast/mesh.h"
#include "raycast/render.h"

namespace raycast::testing {

// The same hit or miss: object and triangle, and t and every normal component bit for bit.
bool same_hit(const std::optional<Hit>& x, const std::optional<Hit>& y);

// Every how many rays the fast path's tests also run the exhaustive reference (first_hit
// over every object), from $RAYCAST_TEST_REFERENCE_STRIDE: 1 (every ray) unless set. The
// sanitizer suite (`make asan`) sets 4, since under ASan the exhaustive loop takes most of
// its time; every fast path still runs on every ray there and is compared with the others,
// and the release suite compares every ray with the reference. Anything but a positive
// integer stops the tests with a message.
std::size_t reference_stride();

// The mesh with every vertex coordinate rounded to the nearest float: a mesh whose
// tree holds float corners (BvhFloatPacket), as meshes read from STL do.
Mesh with_float_corners(Mesh mesh);

// The point with each coordinate rounded to the nearest float.
Eigen::Vector3d float_point(const Eigen::Vector3d& x);

// While one of these lives, build_scene_bvh stores float corners whenever every corner is
// a float, small trees too (by default only trees above 2 MiB get them), so that tests of
// small scenes reach the float packets.
class FloatCornersWheneverExact {
 public:
  FloatCornersWheneverExact();
  ~FloatCornersWheneverExact();
  FloatCornersWheneverExact(const FloatCornersWheneverExact&) = delete;
  FloatCornersWheneverExact& operator=(const FloatCornersWheneverExact&) = delete;
};

// ../shared/seed-scenes beside the project (or under $RAYCAST_SHARED_DIR), or nothing when absent.
std::optional<std::filesystem::path> seed_scenes_folder();

// Reads a PNG into an Image with its own channel count; throws on failure.
Image read_png(const std::filesystem::path& path);

// What a finished command did.
struct CommandResult {
  int exit_code;
  std::string out;
  std::string err;
};

// Runs the raycast command with these arguments, capturing stdout and stderr.
CommandResult run_raycast(const std::vector<std::string>& arguments);

// A fresh, empty folder under the system temporary folder, removed when this object dies.
class TemporaryFolder {
 public:
  TemporaryFolder();
  ~TemporaryFolder();
  TemporaryFolder(const TemporaryFolder&) = delete;
  TemporaryFolder& operator=(const TemporaryFolder&) = delete;
  const std::filesystem::path& path() const { return path_; }
  // Writes text to a file in this folder and returns its path.
  std::filesystem::path write(const std::string& name, const std::string& text) const;

 private:
  std::filesystem::path path_;
};

// Every file below a folder (recursively), as paths relative to it.
std::vector<std::string> list_files(const std::filesystem::path& folder);

}  // namespace raycast::testing
