#include "raycast/mesh_info.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "raycast/error.h"
#include "raycast/ray_queries.h"

namespace raycast {

namespace {

void extend(std::optional<Bounds>& bounds, const Eigen::Vector3d& lower, const Eigen::Vector3d& upper) {
  if (!bounds) {
    bounds = Bounds{lower, upper};
    return;
  }
  bounds->lower = bounds->lower.cwiseMin(lower);
  bounds->upper = bounds->upper.cwiseMax(upper);
}

// The hash of a point by value (0 and -0 alike, as == has them): its coordinates'
// bits, mixed so that the top bits depend on every input bit (Fibonacci hashing).
std::uint64_t point_hash(const Eigen::Vector3d& point) {
  std::uint64_t hash = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const double value = point[axis] + 0.0;  // -0 + 0 = +0
    std::uint64_t bits;
    std::memcpy(&bits, &value, sizeof bits);
    hash = (hash ^ bits) * 0x9E3779B97F4A7C15ull;
    hash ^= hash >> 29;
  }
  return hash;
}

// Numbers every used vertex by its coordinates: equal points get equal ids, in order
// of first use (unused vertices get 0). The vertices in order of first use go through
// an open-addressing table of points, each slot's hash tag beside its id so that
// only a matching tag reads the point; the slot of a vertex a few ahead is asked for
// early, since on a big mesh each lookup would otherwise wait for memory.
std::vector<std::uint32_t> weld_ids(const Mesh& mesh, std::vector<Eigen::Vector3d>& points) {
  constexpr std::uint32_t unset = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> id_of(mesh.vertices.size(), unset);
  std::vector<std::int32_t> first_used;  // vertex indices in order of first use
  for (const auto& triangle : mesh.triangles)
    for (const std::int32_t corner : triangle)
      if (id_of[corner] == unset) id_of[corner] = 0, first_used.push_back(corner);

  struct Slot {
    std::uint32_t tag, id;
  };
  int bits = 1;
  while ((std::size_t{1} << bits) < 2 * first_used.size()) ++bits;  // at most half full
  std::vector<Slot> slots(std::size_t{1} << bits, Slot{0, unset});
  const std::size_t mask = slots.size() - 1;
  const auto slot_of = [&](std::uint64_t hash) { return static_cast<std::size_t>(hash >> (64 - bits)); };
  constexpr std::size_t ahead = 8;
  for (std::size_t k = 0; k < first_used.size(); ++k) {
    if (k + ahead < first_used.size())
      __builtin_prefetch(&slots[slot_of(point_hash(mesh.vertices[first_used[k + ahead]]))]);
    const Eigen::Vector3d& point = mesh.vertices[first_used[k]];
    const std::uint64_t hash = point_hash(point);
    const auto tag = static_cast<std::uint32_t>(hash);
    for (std::size_t slot = slot_of(hash);; slot = (slot + 1) & mask) {
      Slot& entry = slots[slot];
      if (entry.id == unset) {
        entry = {tag, static_cast<std::uint32_t>(points.size())};
        points.push_back(point);
      } else if (entry.tag != tag || points[entry.id] != point) {
        continue;
      }
      id_of[first_used[k]] = entry.id;
      break;
    }
  }
  return id_of;
}

}  // namespace

std::optional<Bounds> mesh_bounds(const Mesh& mesh) {
  std::optional<Bounds> bounds;
  for (const auto& triangle : mesh.triangles)
    for (const std::int32_t corner : triangle) extend(bounds, mesh.vertices[corner], mesh.vertices[corner]);
  return bounds;
}

bool is_degenerate(const Mesh& mesh, int triangle) {
  const auto& corner = mesh.triangles[triangle];
  const Eigen::Vector3d& a = mesh.vertices[corner[0]];
  return (mesh.vertices[corner[1]] - a).cross(mesh.vertices[corner[2]] - a).squaredNorm() == 0;
}

Mesh weld_vertices(const Mesh& mesh) {
  Mesh welded;
  const std::vector<std::uint32_t> id_of = weld_ids(mesh, welded.vertices);
  welded.triangles.reserve(mesh.triangles.size());
  for (const auto& triangle : mesh.triangles)
    welded.triangles.push_back({static_cast<std::int32_t>(id_of[triangle[0]]), static_cast<std::int32_t>(id_of[triangle[1]]),
                                static_cast<std::int32_t>(id_of[triangle[2]])});
  return welded;
}

MeshInfo describe_mesh(const Mesh& mesh) {
  MeshInfo info;
  info.triangles = mesh.triangles.size();
  info.vertices = mesh.vertices.size();
  info.bounds = mesh_bounds(mesh);
  for (std::size_t k = 0; k < mesh.triangles.size(); ++k)
    info.degenerate_triangles += is_degenerate(mesh, static_cast<int>(k));
  // Closed as contains() needs it (is_closed, by index), once equal corners are one vertex.
  const Mesh welded = weld_vertices(mesh);
  info.distinct_vertices = welded.vertices.size();
  info.closed = !mesh.triangles.empty() && is_closed(welded);
  return info;
}

std::optional<Bounds> object_bounds(const Object& object) {
  if (const auto* sphere = std::get_if<Sphere>(&object)) {
    const Eigen::Vector3d radius = Eigen::Vector3d::Constant(sphere->radius);
    return Bounds{sphere->center - radius, sphere->center + radius};
  }
  if (const auto* triangle = std::get_if<Triangle>(&object)) {
    std::optional<Bounds> bounds;
    for (const Eigen::Vector3d& corner : triangle->corners) extend(bounds, corner, corner);
    return bounds;
  }
  if (const auto* mesh = std::get_if<Mesh>(&object)) return mesh_bounds(*mesh);
  return std::nullopt;
}

std::optional<Bounds> bounded_objects_bounds(const Scene& scene) {
  std::optional<Bounds> bounds;
  for (const Object& object : scene.objects)
    if (const std::optional<Bounds> box = object_bounds(object)) extend(bounds, box->lower, box->upper);
  return bounds;
}

std::vector<std::filesystem::path> scene_mesh_files(const std::filesystem::path& scene_file, const LoadLimits& limits) {
  std::ifstream in(scene_file, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  const nlohmann::json root = nlohmann::json::parse(text.str(), [&](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
    return depth <= limits.max_json_depth;
  }, false);
  if (!root.is_object() || !root.contains("objects") || !root["objects"].is_array())
    throw InputError(scene_file.string(), "objects", "must be an array");
  std::vector<std::filesystem::path> files;
  for (const nlohmann::json& object : root["objects"]) {
    std::filesystem::path file;
    for (const char* key : {"stl", "mesh"})
      if (object.is_object() && object.contains(key) && object[key].is_string())
        file = scene_file.parent_path() / object[key].get<std::string>();
    files.push_back(file);
  }
  return files;
}

std::string mesh_file_format(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (extension == ".stl") {
    // As parse_stl decides: binary when the size matches the header's triangle count.
    std::ifstream in(path, std::ios::binary);
    char header[84] = {};
    in.read(header, sizeof header);
    std::error_code error;
    const auto size = std::filesystem::file_size(path, error);
    std::uint32_t count = 0;
    std::memcpy(&count, header + 80, 4);
    if (in.gcount() == 84 && !error && size == 84 + 50 * static_cast<std::uintmax_t>(count)) return "stl (binary)";
    return "stl (ascii)";
  }
  return extension.empty() ? "" : extension.substr(1);
}

}  // namespace raycast
