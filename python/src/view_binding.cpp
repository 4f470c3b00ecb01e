// One view's files as `raycast render` writes them, orbits, and cameras.json: the
// library's view_files.h and orbit.h for the batch tool (raycast.batch), so that a batch
// writes the command's bytes.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nanobind/stl/array.h>
#include <nanobind/stl/filesystem.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "arrays.h"
#include "bindings.h"
#include "checks.h"
#include "raycast/atomic_write.h"
#include "raycast/orbit.h"
#include "raycast/view_files.h"
#include "run_query.h"
#include "scene_handle.h"

namespace raycast_python {

using namespace nb::literals;

namespace {

raycast::ViewSettings settings_of(int width, int height, const std::string& format,
                                  const std::vector<std::string>& passes) {
  if (static_cast<long long>(width) * height > raycast::default_max_pixels)
    throw std::invalid_argument("width, height: more than " + std::to_string(raycast::default_max_pixels) + " pixels");
  return raycast::make_view_settings(width, height, raycast::view_format(format), passes);
}

}  // namespace

void bind_views(nb::module_& m) {
  m.def("write_view",
        [](SceneHandle& h, const raycast::Camera& camera, const std::filesystem::path& folder, int width, int height,
           const std::string& format, const std::vector<std::string>& passes, int threads) {
          const raycast::ViewSettings settings = settings_of(width, height, format, passes);
          run_query(threads, false, [&](const raycast::CancelFlag*) {
            std::shared_lock lock(h.objects_lock);
            raycast::write_view(h.scene, &h.current_bvh(), camera, settings, folder);
          });
        },
        "scene"_a, "camera"_a, "folder"_a, "width"_a, "height"_a, "format"_a, "passes"_a, "threads"_a = 0,
        "Casts one view and writes its files into folder (created if missing) as `raycast render`\n"
        "writes them, all or none. Raises ValueError for bad settings, InputError for a folder\n"
        "that cannot be written.");
  m.def("build_bvh",
        [](SceneHandle& h, int threads) {
          run_query(threads, false, [&](const raycast::CancelFlag*) {
            std::shared_lock lock(h.objects_lock);
            h.current_bvh();
          });
        },
        "scene"_a, "threads"_a = 0,
        "Builds the scene's BVH now, on that many threads (0: every core), so that views run\n"
        "one per thread afterwards share it instead of building it on one thread.");
  m.def("view_file_names",
        [](const std::string& format, const std::vector<std::string>& passes) {
          return raycast::view_file_names(settings_of(1, 1, format, passes));
        },
        "format"_a, "passes"_a, "The names of the files one view writes (empty passes: all of the format).");
  m.def("view_pass_names", [](const std::string& format) { return raycast::view_pass_names(raycast::view_format(format)); },
        "format"_a, "The pass names of a format, in the order the command lists them.");
  m.def("view_folder_name", &raycast::view_folder_name, "view"_a, "The folder of view k: 0000, 0001, ...");
  m.def("write_cameras_listing",
        [](const std::filesystem::path& path, const std::string& scene_path, const std::vector<raycast::Camera>& views) {
          const std::string text = raycast::cameras_listing(scene_path, views);
          raycast::AtomicFileGroup group;
          group.add(path, std::vector<unsigned char>(text.begin(), text.end()));
          group.commit();
        },
        "path"_a, "scene_path"_a, "views"_a, "Writes cameras.json as `raycast render --orbit` writes it, atomically.");
  m.def("orbit_cameras",
        [](const raycast::Camera& camera, const std::array<double, 3>& centre, const std::array<double, 3>& up,
           int count) {
          if (count <= 0) throw std::invalid_argument("count: must be positive, got " + std::to_string(count));
          return raycast::orbit_cameras(camera, checked_vector(centre, "centre"), checked_direction(up, "up"), count);
        },
        "camera"_a, "centre"_a, "up"_a, "count"_a, "The count views of an orbit of camera about centre along up (orbit.h).");
  m.def("default_orbit_centre",
        [](SceneHandle& h, const raycast::Camera& camera) {
          std::shared_lock lock(h.objects_lock);
          const Eigen::Vector3d centre = raycast::default_orbit_centre(h.scene, camera);
          return std::array<double, 3>{centre.x(), centre.y(), centre.z()};
        },
        "scene"_a, "camera"_a, "The point `raycast render --orbit` turns about when no --look-at is given.");
}

}  // namespace raycast_python
