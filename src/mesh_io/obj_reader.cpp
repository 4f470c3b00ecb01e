#include <tiny_obj_loader.h>

#include "mesh_checks.h"
#include "raycast/error.h"
#include "raycast/mesh_io.h"

namespace raycast {

using detail::check_triangle_limit;
using detail::is_valid_vertex;

namespace {

// tinyobjloader's error text can run over several lines; keep the first.
std::string first_line(std::string message) {
  if (auto newline = message.find_first_of("\r\n"); newline != std::string::npos) message.resize(newline);
  return message;
}

}  // namespace

Mesh parse_obj(const std::string& text, const std::string& file, const LoadLimits& limits) {
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  // Materials are not needed, and must not be looked up beside an untrusted file.
  if (!reader.ParseFromString(text, "", config)) {
    const std::string message = first_line(reader.Error());
    throw InputError(file, "", "malformed OBJ: " + (message.empty() ? std::string("unreadable") : message));
  }
  const auto& positions = reader.GetAttrib().vertices;
  Mesh mesh;
  mesh.vertices.reserve(positions.size() / 3);
  for (std::size_t k = 0; k + 2 < positions.size(); k += 3) {
    const Eigen::Vector3d vertex(positions[k], positions[k + 1], positions[k + 2]);
    if (!is_valid_vertex(vertex))
      throw InputError(file, "vertex " + std::to_string(k / 3 + 1), "coordinates must be finite and at most 1e60 in magnitude");
    mesh.vertices.push_back(vertex);
  }
  long long count = 0;
  for (const auto& shape : reader.GetShapes()) count += static_cast<long long>(shape.mesh.indices.size() / 3);
  check_triangle_limit(count, limits.max_triangles, file);
  mesh.triangles.reserve(count);
  for (const auto& shape : reader.GetShapes()) {
    const auto& indices = shape.mesh.indices;
    for (std::size_t k = 0; k + 2 < indices.size(); k += 3) {
      std::array<std::int32_t, 3> corner_ids{};
      for (int corner = 0; corner < 3; ++corner) {
        const int id = indices[k + corner].vertex_index;
        if (id < 0 || static_cast<std::size_t>(id) >= mesh.vertices.size())
          throw InputError(file, "shape \"" + shape.name + "\"",
                           "face refers to vertex " + std::to_string(id + 1) + " of " +
                               std::to_string(mesh.vertices.size()));
        corner_ids[corner] = id;
      }
      mesh.triangles.push_back(corner_ids);
    }
  }
  return mesh;
}

}  // namespace raycast
