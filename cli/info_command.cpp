#include "info_command.h"

#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "parse.h"
#include "raycast/error.h"
#include "raycast/mesh_info.h"
#include "raycast/scene_io.h"

namespace raycast::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

// Everything `raycast info` is told.
struct InfoParams {
  std::string scene;
  bool json = false;
  std::string max_triangles = std::to_string(LoadLimits{}.max_triangles);
  std::string max_mesh_bytes = std::to_string(LoadLimits{}.max_mesh_bytes);
};

ordered_json vector_json(const Eigen::Vector3d& v) { return ordered_json::array({v.x(), v.y(), v.z()}); }

ordered_json bounds_json(const std::optional<Bounds>& bounds) {
  if (!bounds) return nullptr;
  return {{"lower", vector_json(bounds->lower)}, {"upper", vector_json(bounds->upper)}};
}

// One object as JSON: its index, type and what describes it.
ordered_json object_json(const Object& object, std::size_t index, const fs::path& mesh_file) {
  ordered_json entry = {{"index", index}};
  if (const auto* sphere = std::get_if<Sphere>(&object)) {
    entry["type"] = "sphere";
    entry["center"] = vector_json(sphere->center);
    entry["radius"] = sphere->radius;
  } else if (const auto* plane = std::get_if<Plane>(&object)) {
    entry["type"] = "plane";
    entry["point"] = vector_json(plane->point);
    entry["normal"] = vector_json(plane->normal);
  } else if (const auto* triangle = std::get_if<Triangle>(&object)) {
    entry["type"] = "triangle";
    entry["corners"] = ordered_json::array(
        {vector_json(triangle->corners[0]), vector_json(triangle->corners[1]), vector_json(triangle->corners[2])});
  } else {
    const MeshInfo info = describe_mesh(std::get<Mesh>(object));
    std::error_code error;
    const auto size = fs::file_size(mesh_file, error);
    entry["type"] = "soup";
    entry["file"] = mesh_file.string();
    entry["format"] = mesh_file_format(mesh_file);
    entry["file_bytes"] = error ? ordered_json(nullptr) : ordered_json(size);
    entry["triangles"] = info.triangles;
    entry["vertices"] = info.vertices;
    entry["distinct_vertices"] = info.distinct_vertices;
    entry["bounds"] = bounds_json(info.bounds);
    entry["degenerate_triangles"] = info.degenerate_triangles;
    entry["closed"] = info.closed;
  }
  return entry;
}

std::string text_of(const ordered_json& value) {
  if (value.is_array()) {
    std::string text = "(";
    for (std::size_t k = 0; k < value.size(); ++k) text += (k ? ", " : "") + text_of(value[k]);
    return text + ")";
  }
  if (value.is_string()) return value.get<std::string>();
  return value.dump();
}

std::string bounds_text(const ordered_json& bounds) {
  return bounds.is_null() ? "none" : text_of(bounds["lower"]) + " to " + text_of(bounds["upper"]);
}

// The report for people: one line per fact.
void print_text(const ordered_json& report) {
  const ordered_json& camera = report["camera"];
  std::cout << "scene: " << text_of(report["scene"]) << "\n"
            << "camera: eye " << text_of(camera["eye"]) << ", look " << text_of(camera["look"]) << ", up "
            << text_of(camera["up"]) << ", focal length " << text_of(camera["focal_length"]) << ", image plane "
            << text_of(camera["width"]) << " x " << text_of(camera["height"]) << "\n"
            << "objects: " << report["objects"].size() << "\n";
  for (const ordered_json& object : report["objects"]) {
    std::cout << "  [" << object["index"].get<std::size_t>() << "] " << text_of(object["type"]);
    const std::string type = object["type"];
    if (type == "sphere") std::cout << ": center " << text_of(object["center"]) << ", radius " << text_of(object["radius"]);
    if (type == "plane") std::cout << ": point " << text_of(object["point"]) << ", normal " << text_of(object["normal"]);
    if (type == "triangle") std::cout << ": corners " << text_of(object["corners"]);
    if (type == "soup")
      std::cout << ": " << text_of(object["file"]) << " (" << text_of(object["format"]) << ", "
                << text_of(object["file_bytes"]) << " bytes)\n      " << text_of(object["triangles"]) << " triangles, "
                << text_of(object["vertices"]) << " vertices (" << text_of(object["distinct_vertices"])
                << " distinct), " << text_of(object["degenerate_triangles"]) << " degenerate, "
                << (object["closed"].get<bool>() ? "closed" : "not closed") << "\n      bounds "
                << bounds_text(object["bounds"]);
    std::cout << "\n";
  }
  std::cout << "triangles: " << text_of(report["triangles"]) << "\n"
            << "bounds (planes left out): " << bounds_text(report["bounds"]) << "\n";
}

int run_info(const InfoParams& params) {
  LoadLimits limits;
  limits.max_triangles = parse_positive_whole("--max-triangles", params.max_triangles);
  limits.max_mesh_bytes = parse_positive_whole("--max-mesh-bytes", params.max_mesh_bytes);
  const fs::path scene_path = params.scene.empty() ? default_scene_path() : fs::path(params.scene);
  const Scene scene = load_scene(scene_path, limits);
  const std::vector<fs::path> mesh_files = scene_mesh_files(scene_path, limits);
  const Camera& camera = scene.camera;
  ordered_json report = {
      {"scene", scene_path.string()},
      {"camera",
       {{"type", "perspective"}, {"focal_length", camera.focal_length}, {"eye", vector_json(camera.eye)},
        {"up", vector_json(camera.v)}, {"look", vector_json(-camera.w)}, {"width", camera.width},
        {"height", camera.height}}},
      {"objects", ordered_json::array()},
  };
  for (std::size_t k = 0; k < scene.objects.size(); ++k)
    report["objects"].push_back(object_json(scene.objects[k], k, k < mesh_files.size() ? mesh_files[k] : fs::path()));
  report["triangles"] = count_triangles(scene);
  report["bounds"] = bounds_json(bounded_objects_bounds(scene));
  if (params.json) std::cout << report.dump(2) << "\n";
  else print_text(report);
  return 0;
}

}  // namespace

Subcommand add_info_command(CLI::App& app) {
  auto params = std::make_shared<InfoParams>();
  CLI::App* info = app.add_subcommand("info", "Describe a scene: its camera, objects, meshes and bounds.");
  info->add_option("scene", params->scene, "Scene JSON file (default: the project's default scene)");
  info->add_flag("--json", params->json, "Print the report as JSON");
  info->add_option("--max-triangles", params->max_triangles, "Refuse meshes with more triangles than this")
      ->capture_default_str();
  info->add_option("--max-mesh-bytes", params->max_mesh_bytes, "Refuse mesh files larger than this")
      ->capture_default_str();
  return {info, [params] { return run_info(*params); }};
}

}  // namespace raycast::cli
