#include "raycast/scene_io.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "raycast/error.h"
#include "raycast/mesh_io.h"

namespace raycast {

namespace {

using nlohmann::json;

// Shortest text that reads back as the same double.
std::string format_number(double value) {
  char text[32];
  auto result = std::to_chars(text, text + sizeof text, value);
  return std::string(text, result.ptr);
}

// A JSON value as it would appear in the file, cut short when long.
std::string describe(const json& value) {
  if (value.is_number() && !value.is_boolean()) return format_number(value.get<double>());
  std::string text = value.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return text;
}

// Reads one scene file, keeping the file name and the JSON path of every field for errors.
class SceneReader {
 public:
  SceneReader(std::string file, std::filesystem::path folder, const LoadLimits& limits)
      : file_(std::move(file)), folder_(std::move(folder)), limits_(limits) {}

  Scene read(const json& root) {
    if (!root.is_object()) fail("", "must be a JSON object with camera and objects, got " + describe(root));
    Scene scene;
    scene.camera = read_camera(member(root, "camera", ""), "camera");
    const json& objects = member(root, "objects", "");
    if (!objects.is_array()) fail("objects", "must be an array, got " + describe(objects));
    for (std::size_t k = 0; k < objects.size(); ++k)
      scene.objects.push_back(read_object(objects[k], "objects[" + std::to_string(k) + "]"));
    return scene;
  }

 private:
  [[noreturn]] void fail(const std::string& field, const std::string& problem) const {
    throw InputError(file_, field, problem);
  }

  static std::string child(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }

  const json& member(const json& parent, const std::string& key, const std::string& path) const {
    if (!parent.is_object()) fail(path, "must be a JSON object, got " + describe(parent));
    auto found = parent.find(key);
    if (found == parent.end()) fail(child(path, key), "missing");
    return *found;
  }

  double number(const json& value, const std::string& path) const {
    // Booleans are not numbers here, although nlohmann would convert them.
    if (!value.is_number() || value.is_boolean())
      fail(path, "must be a number, got " + describe(value));
    const double x = value.get<double>();
    if (!std::isfinite(x)) fail(path, "must be a finite number, got " + describe(value));
    if (std::abs(x) > max_coordinate)
      fail(path, "must be at most " + format_number(max_coordinate) + " in magnitude, got " + describe(value));
    return x;
  }

  double positive_number(const json& value, const std::string& path) const {
    const double x = number(value, path);
    if (!(x > 0)) fail(path, "must be a positive number, got " + describe(value));
    if (x < min_positive_size)
      fail(path, "must be at least " + format_number(min_positive_size) + ", got " + describe(value));
    return x;
  }

  Eigen::Vector3d vector3(const json& value, const std::string& path) const {
    if (!value.is_array() || value.size() != 3)
      fail(path, "must be an array of 3 numbers, got " + describe(value));
    return {number(value[0], path + "[0]"), number(value[1], path + "[1]"),
            number(value[2], path + "[2]")};
  }

  Eigen::Vector3d nonzero_vector3(const json& value, const std::string& path) const {
    Eigen::Vector3d v = vector3(value, path);
    // stableNorm: a tiny vector whose squared length underflows still has a direction.
    if (!(v.stableNorm() > 0)) fail(path, "must be a non-zero vector, got " + describe(value));
    return v;
  }

  std::string string_field(const json& parent, const std::string& key, const std::string& path) const {
    const json& value = member(parent, key, path);
    if (!value.is_string()) fail(child(path, key), "must be a string, got " + describe(value));
    return value.get<std::string>();
  }

  Camera read_camera(const json& value, const std::string& path) const {
    if (!value.is_object()) fail(path, "must be a JSON object, got " + describe(value));
    const std::string type = string_field(value, "type", path);
    if (type != "perspective")
      fail(child(path, "type"), "unknown camera type \"" + type + "\" (expected \"perspective\")");
    const double focal_length = positive_number(member(value, "focal_length", path), child(path, "focal_length"));
    const Eigen::Vector3d eye = vector3(member(value, "eye", path), child(path, "eye"));
    const Eigen::Vector3d up = nonzero_vector3(member(value, "up", path), child(path, "up"));
    const Eigen::Vector3d look = nonzero_vector3(member(value, "look", path), child(path, "look"));
    const double width = positive_number(member(value, "width", path), child(path, "width"));
    const double height = positive_number(member(value, "height", path), child(path, "height"));
    try {
      return make_camera(eye, look, up, focal_length, width, height);
    } catch (const std::invalid_argument&) {
      fail(child(path, "up"), "must not be parallel to look");
    }
  }

  Object read_object(const json& value, const std::string& path) const {
    if (!value.is_object()) fail(path, "must be a JSON object, got " + describe(value));
    const std::string type = string_field(value, "type", path);
    if (type == "sphere") {
      return Sphere{vector3(member(value, "center", path), child(path, "center")),
                    positive_number(member(value, "radius", path), child(path, "radius"))};
    }
    if (type == "plane") {
      return Plane{vector3(member(value, "point", path), child(path, "point")),
                   nonzero_vector3(member(value, "normal", path), child(path, "normal")).normalized()};
    }
    if (type == "triangle") {
      const std::string corners_path = child(path, "corners");
      const json& corners = member(value, "corners", path);
      if (!corners.is_array() || corners.size() != 3)
        fail(corners_path, "must be an array of 3 corners, got " + describe(corners));
      Triangle triangle;
      for (int k = 0; k < 3; ++k)
        triangle.corners[k] = vector3(corners[k], corners_path + "[" + std::to_string(k) + "]");
      return triangle;
    }
    if (type == "soup") return read_soup(value, path);
    fail(child(path, "type"),
         "unknown object type \"" + type + "\" (expected sphere, plane, triangle or soup)");
  }

  // A soup names its mesh by "stl" (the course's key) or "mesh" (any supported format).
  Object read_soup(const json& value, const std::string& path) const {
    const bool has_stl = value.contains("stl"), has_mesh = value.contains("mesh");
    if (has_stl == has_mesh)
      fail(path, has_stl ? "has both \"stl\" and \"mesh\"; give one"
                         : "missing \"stl\" or \"mesh\" (the mesh file)");
    const std::string key = has_stl ? "stl" : "mesh";
    const std::string name = string_field(value, key, path);
    if (name.empty()) fail(child(path, key), "must name a mesh file, got \"\"");
    const std::filesystem::path mesh_path = folder_ / name;
    try {
      if (has_stl) return load_stl(mesh_path, limits_);
      return load_mesh(mesh_path, limits_);
    } catch (const InputError& error) {
      // Name the scene field too, so the user knows which object's mesh is bad.
      fail(child(path, key), error.what());
    }
  }

  std::string file_;
  std::filesystem::path folder_;
  LoadLimits limits_;
};

// Parses JSON, refusing nesting deeper than the limit before it is built.
json parse_json(const std::string& text, const std::string& file, int max_depth) {
  try {
    return json::parse(text, [&](int depth, json::parse_event_t, json&) {
      if (depth > max_depth)
        throw InputError(file, "", "JSON nested deeper than " + std::to_string(max_depth) + " levels");
      return true;
    });
  } catch (const json::exception& error) {
    // nlohmann's messages start with "[json.exception.parse_error.101] "; keep the rest.
    std::string message = error.what();
    if (auto end = message.find("] "); end != std::string::npos) message = message.substr(end + 2);
    throw InputError(file, "", message);
  }
}

}  // namespace

Scene parse_scene(const std::string& text, const std::string& file,
                  const std::filesystem::path& folder, const LoadLimits& limits) {
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    throw InputError(file, "", "is empty (expected a JSON object with camera and objects)");
  const json root = parse_json(text, file, limits.max_json_depth);
  return SceneReader(file, folder, limits).read(root);
}

Scene load_scene(const std::filesystem::path& path, const LoadLimits& limits) {
  const std::string file = path.string();
  std::error_code error;
  if (std::filesystem::is_directory(path, error))
    throw InputError(file, "", "is a folder, not a scene file");
  if (std::filesystem::exists(path, error) && !std::filesystem::is_regular_file(path, error))
    throw InputError(file, "", "is not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(file, "", "cannot be read (" + std::string(std::strerror(errno)) + ")");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(file, "", "read failed");
  return parse_scene(text.str(), file, path.parent_path(), limits);
}

}  // namespace raycast
