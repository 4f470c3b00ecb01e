#include "raycast/view_files.h"

#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include <nlohmann/json.hpp>

#include "raycast/bvh.h"
#include "raycast/error.h"
#include "raycast/hit_data_io.h"
#include "raycast/image_io.h"

namespace raycast {

namespace {

namespace fs = std::filesystem;

const std::vector<std::string> image_pass_names{"id", "depth", "normal"};

// The float passes in hit_pass_names() order, to tell which are selected.
constexpr bool HitPasses::*hit_pass_members[] = {&HitPasses::t,         &HitPasses::distance,
                                                 &HitPasses::object,    &HitPasses::primitive,
                                                 &HitPasses::position,  &HitPasses::normal_vector};

std::string extension_of(ViewFormat format) {
  switch (format) {
    case ViewFormat::png: return ".png";
    case ViewFormat::ppm: return ".ppm";
    case ViewFormat::npy: return ".npy";
    case ViewFormat::exr: return ".exr";
  }
  return "";
}

// The camera as the scene format writes it.
nlohmann::ordered_json camera_json(const Camera& camera) {
  auto vector = [](const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); };
  return {{"type", "perspective"}, {"focal_length", camera.focal_length}, {"eye", vector(camera.eye)},
          {"up", vector(camera.v)}, {"look", vector(-camera.w)}, {"width", camera.width}, {"height", camera.height}};
}

}  // namespace

void create_output_folder(const fs::path& folder) {
  std::error_code error;
  fs::create_directories(folder, error);
  if (error || !fs::is_directory(folder))
    throw InputError(folder.string(), "", "cannot create the output folder" +
                                              (error ? " (" + error.message() + ")" : std::string(" (a file is in the way)")));
}

ViewFormat view_format(const std::string& name) {
  if (name == "png") return ViewFormat::png;
  if (name == "ppm") return ViewFormat::ppm;
  if (name == "npy") return ViewFormat::npy;
  if (name == "exr") return ViewFormat::exr;
  throw std::invalid_argument("format: expected png, ppm, npy or exr, got \"" + name + "\"");
}

bool is_image_format(ViewFormat format) { return format == ViewFormat::png || format == ViewFormat::ppm; }

const std::vector<std::string>& view_pass_names(ViewFormat format) {
  return is_image_format(format) ? image_pass_names : hit_pass_names();
}

ViewSettings make_view_settings(int width, int height, ViewFormat format, const std::vector<std::string>& passes) {
  if (width <= 0 || height <= 0)
    throw std::invalid_argument("width, height: must be positive, got " + std::to_string(width) + " x " +
                                std::to_string(height));
  ViewSettings settings;
  settings.width = width;
  settings.height = height;
  settings.format = format;
  const std::vector<std::string>& names = view_pass_names(format);
  const std::vector<std::string>& chosen = passes.empty() ? names : passes;
  settings.image_passes = {false, false, false};
  settings.hit_passes = {false, false, false, false, false, false};
  for (const std::string& pass : chosen) {
    bool known = false;
    for (const std::string& name : names) known = known || name == pass;
    if (!known) {
      std::string list;
      for (const std::string& name : names) list += (list.empty() ? "" : ", ") + name;
      throw std::invalid_argument("passes: \"" + pass + "\" is not a pass of this format (expected " + list + ")");
    }
    if (pass == "id") settings.image_passes.id = true;
    if (pass == "depth") settings.image_passes.depth = true;
    if (pass == "normal") settings.image_passes.normal = true;
    select_hit_pass(settings.hit_passes, pass);
  }
  return settings;
}

std::vector<std::string> view_file_names(const ViewSettings& settings) {
  const std::string extension = extension_of(settings.format);
  std::vector<std::string> names;
  if (is_image_format(settings.format)) {
    if (settings.image_passes.id) names.push_back("id" + extension);
    if (settings.image_passes.depth) names.push_back("depth" + extension);
    if (settings.image_passes.normal) names.push_back("normal" + extension);
  } else if (settings.format == ViewFormat::exr) {
    names.push_back("hits.exr");
  } else {
    for (std::size_t k = 0; k < hit_pass_names().size(); ++k)
      if (settings.hit_passes.*hit_pass_members[k]) names.push_back(hit_pass_names()[k] + extension);
  }
  return names;
}

ViewData compute_view(const Scene& scene, const SceneBvh* bvh, const Camera& camera, const ViewSettings& settings,
                      const RowsDone& rows_done) {
  ViewData data;
  if (!is_image_format(settings.format)) {
    data.maps = bvh ? cast_hit_maps(scene, *bvh, camera, settings.width, settings.height, settings.hit_passes, rows_done)
                    : cast_hit_maps(scene, camera, settings.width, settings.height, settings.hit_passes, rows_done);
    return data;
  }
  RenderOptions options;
  options.width = settings.width;
  options.height = settings.height;
  options.passes = settings.image_passes;
  options.rows_done = rows_done;
  if (bvh) {
    data.images = render(scene, *bvh, camera, options);
  } else {
    // The exhaustive render draws the scene's own camera; the copy costs far less than
    // the reference path's every-object-per-pixel search.
    Scene viewed = scene;
    viewed.camera = camera;
    options.accelerator = Accelerator::exhaustive;
    data.images = render(viewed, options);
  }
  return data;
}

void add_view_files(AtomicFileGroup& group, const fs::path& folder, const ViewData& data,
                    const ViewSettings& settings) {
  if (!is_image_format(settings.format)) {
    add_hit_data_files(group, folder, data.maps, settings.hit_passes,
                       settings.format == ViewFormat::exr ? HitDataFormat::exr : HitDataFormat::npy);
    return;
  }
  const ImageFormat format = settings.format == ViewFormat::ppm ? ImageFormat::ppm : ImageFormat::png;
  const std::string extension = extension_of(settings.format);
  if (settings.image_passes.id) group.add(folder / ("id" + extension), encode_image(data.images.id, format));
  if (settings.image_passes.depth) group.add(folder / ("depth" + extension), encode_image(data.images.depth, format));
  if (settings.image_passes.normal) group.add(folder / ("normal" + extension), encode_image(data.images.normal, format));
}

void write_view(const Scene& scene, const SceneBvh* bvh, const Camera& camera, const ViewSettings& settings,
                const fs::path& folder) {
  const ViewData data = compute_view(scene, bvh, camera, settings);
  create_output_folder(folder);
  AtomicFileGroup group;
  add_view_files(group, folder, data, settings);
  group.commit();
}

std::string view_folder_name(std::size_t view) {
  std::ostringstream name;
  name << std::setw(4) << std::setfill('0') << view;
  return name.str();
}

std::string cameras_listing(const std::string& scene_path, const std::vector<Camera>& views) {
  nlohmann::ordered_json listing = {{"scene", scene_path}, {"views", nlohmann::json::array()}};
  for (std::size_t k = 0; k < views.size(); ++k)
    listing["views"].push_back({{"folder", view_folder_name(k)}, {"camera", camera_json(views[k])}});
  return listing.dump(2) + "\n";
}

}  // namespace raycast
