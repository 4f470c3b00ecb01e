#pragma once
// The benchmark's scenes: generated ones, their meshes written as binary STL so that
// both sides load them from files, and the arbitrary rays of the incoherent test.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "embree_backend.h"
#include "raycast/scene.h"

namespace raycast::bench {

// A scene to measure, made on demand (some are large).
struct BenchScene {
  std::string name;
  std::function<Scene()> make;
};

// The generated scenes, smallest first.
std::vector<BenchScene> generated_scenes();

// A scene ready for both sides: every mesh written to a binary STL file and left
// empty in `skeleton` (the rest of the scene, camera included, as made).
struct PreparedScene {
  Scene skeleton;
  std::vector<std::filesystem::path> mesh_files;  // by object index; empty where no mesh
  double triangles = 0;
};

// Writes the scene's meshes into folder and keeps the rest.
PreparedScene prepare_scene(Scene scene, const std::string& name, const std::filesystem::path& folder);

// raycast's side of a prepared scene: the skeleton with its meshes loaded by load_mesh.
Scene load_prepared_scene(const PreparedScene& prepared);

// count rays with origins uniform in the box of the scene's bounded objects and
// directions uniform on the sphere, from a fixed seed.
RaySet make_random_rays(const Scene& scene, std::size_t count, std::uint64_t seed);

}  // namespace raycast::bench
