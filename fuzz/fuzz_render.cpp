// Fuzz target: the whole load -> render path at a tiny image size. Scenes may name the
// meshes "knot.stl", "sphere.obj" and "field.stl", written once at start-up.

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <tbb/global_control.h>

#include "fuzz_support.h"
#include "raycast/first_hit.h"
#include "raycast/mesh_gen.h"
#include "raycast/mesh_io.h"
#include "raycast/render.h"
#include "raycast/scene_io.h"

namespace {

std::filesystem::path mesh_folder;

void write_obj(const raycast::Mesh& mesh, const std::filesystem::path& path) {
  std::FILE* out = std::fopen(path.c_str(), "w");
  for (const auto& v : mesh.vertices) std::fprintf(out, "v %.17g %.17g %.17g\n", v.x(), v.y(), v.z());
  for (const auto& t : mesh.triangles) std::fprintf(out, "f %d %d %d\n", t[0] + 1, t[1] + 1, t[2] + 1);
  std::fclose(out);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  mesh_folder = std::filesystem::temp_directory_path() / ("raycast-fuzz-meshes-" + std::to_string(::getpid()));
  std::filesystem::create_directories(mesh_folder);
  raycast::save_stl(raycast::make_torus_knot(2, 3, 1, 0.2, 40, 8), mesh_folder / "knot.stl");
  raycast::save_stl(raycast::make_height_field(12, 5), mesh_folder / "field.stl");
  write_obj(raycast::make_uv_sphere({0, 0, 0}, 1, 8, 12), mesh_folder / "sphere.obj");
  std::atexit([] { std::filesystem::remove_all(mesh_folder); });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
  return raycast::fuzz::run_one([&] {
    raycast::LoadLimits limits;
    limits.max_triangles = 100'000;
    const raycast::Scene scene = raycast::parse_scene(raycast::fuzz::as_text(data, size), "fuzz.json", mesh_folder, limits);
    const raycast::Images images = raycast::render(scene, raycast::RenderOptions{6, 4, {}});
    if (images.id.pixels.size() != 6u * 4 * 3) std::abort();
    // A NaN would turn into some byte silently, so check the hits behind the pixels.
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < 6; ++j) {
        const raycast::Ray ray = raycast::viewing_ray(scene.camera, i, j, 6, 4);
        const auto hit = raycast::first_hit(scene, ray, 1.0);
        if (hit && (!std::isfinite(hit->t) || hit->t < 1 || !hit->normal.allFinite())) std::abort();
      }
    }
  });
}
