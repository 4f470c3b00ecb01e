#pragma once
// One view's files as `raycast render` writes them (id/depth/normal images, or the float
// passes as NPY or OpenEXR), shared by the command and the batch tool so that both write
// the same bytes for the same camera.

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "raycast/atomic_write.h"
#include "raycast/camera.h"
#include "raycast/hit_maps.h"
#include "raycast/render.h"
#include "raycast/scene.h"

namespace raycast {

struct SceneBvh;

// The file formats of a view: images (png, ppm) or float data (npy, exr).
enum class ViewFormat { png, ppm, npy, exr };

// What to write for each view: its size in pixels, the format and the passes of that
// format (image passes for png/ppm, float passes for npy/exr; the others are ignored).
struct ViewSettings {
  int width = 640;
  int height = 360;
  ViewFormat format = ViewFormat::png;
  Passes image_passes;
  HitPasses hit_passes;
};

// The format of that name ("png", "ppm", "npy", "exr"); throws std::invalid_argument otherwise.
ViewFormat view_format(const std::string& name);

// True for png and ppm, the formats of the id, depth and normal images.
bool is_image_format(ViewFormat format);

// The pass names of a format: id, depth, normal for images, hit_pass_names() otherwise.
const std::vector<std::string>& view_pass_names(ViewFormat format);

// Settings for a format and pass names (empty: every pass of the format); throws
// std::invalid_argument naming a pass the format does not have, or a size that is not positive.
ViewSettings make_view_settings(int width, int height, ViewFormat format, const std::vector<std::string>& passes);

// The names of the files one view writes into its folder, in the order they are added.
std::vector<std::string> view_file_names(const ViewSettings& settings);

// What one view computed: the images, or the float maps, as the settings ask.
struct ViewData {
  Images images;
  HitMaps maps;
};

// Casts one view through camera: with the fast path when bvh (built from scene) is given,
// else with the exact reference path. The same bits either way.
ViewData compute_view(const Scene& scene, const SceneBvh* bvh, const Camera& camera, const ViewSettings& settings,
                      const RowsDone& rows_done = {});

// Adds the view's files (view_file_names) in folder to the group, encoded as the settings ask.
void add_view_files(AtomicFileGroup& group, const std::filesystem::path& folder, const ViewData& data,
                    const ViewSettings& settings);

// Creates an output folder and its parents; throws InputError naming it when it cannot
// be made (or a file is in the way).
void create_output_folder(const std::filesystem::path& folder);

// Computes one view and writes its files into folder (created if missing), all or none.
void write_view(const Scene& scene, const SceneBvh* bvh, const Camera& camera, const ViewSettings& settings,
                const std::filesystem::path& folder);

// The folder name of view k of an orbit or a batch: four digits at least, 0000, 0001, ...
std::string view_folder_name(std::size_t view);

// The text of cameras.json for an orbit or a batch job: the scene path as given and, per
// view, its folder and its camera in the scene format (look = -w, up = v: the frame itself).
std::string cameras_listing(const std::string& scene_path, const std::vector<Camera>& views);

}  // namespace raycast
