#include "raycast/mesh_io.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <tiny_obj_loader.h>

#include "raycast/error.h"

namespace raycast {

namespace {

constexpr std::size_t stl_header_bytes = 84;    // 80-byte header + uint32 triangle count
constexpr std::size_t stl_triangle_bytes = 50;  // normal, 3 corners (float32), uint16

// Unshared corners of this many triangles still fit the int32 vertex indices.
constexpr long long max_indexable_triangles = 715'827'882;

void check_triangle_limit(long long count, long long max_triangles, const std::string& file) {
  if (count > max_indexable_triangles)
    throw InputError(file, "", std::to_string(count) + " triangles exceed the most raycast can index (" +
                                   std::to_string(max_indexable_triangles) + ")");
  if (count > max_triangles)
    throw InputError(file, "", std::to_string(count) + " triangles exceed the limit of " +
                                   std::to_string(max_triangles) +
                                   " (raise it with --max-triangles)");
}

// Mesh corners obey the same bound as scene coordinates (see limits.h).
bool is_valid_vertex(const Eigen::Vector3d& vertex) {
  return vertex.allFinite() && vertex.cwiseAbs().maxCoeff() <= max_coordinate;
}

void check_file_is_readable(const std::filesystem::path& path) {
  std::error_code error;
  if (std::filesystem::is_directory(path, error))
    throw InputError(path.string(), "", "is a folder, not a mesh file");
  const auto status = std::filesystem::status(path, error);
  if (!std::filesystem::exists(status))
    throw InputError(path.string(), "", "cannot be read (no such file)");
  // A FIFO or device could block the reader forever or never end.
  if (!std::filesystem::is_regular_file(status))
    throw InputError(path.string(), "", "is not a regular file");
}

std::string read_file(const std::filesystem::path& path, const LoadLimits& limits) {
  check_file_is_readable(path);
  std::error_code error;
  const auto size = std::filesystem::file_size(path, error);
  if (!error && size > static_cast<std::uintmax_t>(limits.max_mesh_bytes))
    throw InputError(path.string(), "", std::to_string(size) + " bytes exceed the limit of " +
                                            std::to_string(limits.max_mesh_bytes) +
                                            " bytes per mesh file (raise it with --max-mesh-bytes)");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "", "cannot be read (" + std::string(std::strerror(errno)) + ")");
  std::ostringstream bytes;
  bytes << in.rdbuf();
  if (in.bad()) throw InputError(path.string(), "", "read failed");
  return bytes.str();
}

float read_float32(const char* bytes) {
  float value;
  std::memcpy(&value, bytes, sizeof value);  // STL is little-endian, as is x86-64
  return value;
}

Mesh parse_binary_stl(std::string_view bytes, std::size_t count, const std::string& file) {
  Mesh mesh;
  mesh.vertices.reserve(3 * count);
  mesh.triangles.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    const char* record = bytes.data() + stl_header_bytes + k * stl_triangle_bytes;
    std::array<std::int32_t, 3> corner_ids{};
    for (int corner = 0; corner < 3; ++corner) {
      Eigen::Vector3d vertex;
      for (int axis = 0; axis < 3; ++axis)
        vertex[axis] = read_float32(record + 12 + 12 * corner + 4 * axis);
      if (!is_valid_vertex(vertex))
        throw InputError(file, "triangle " + std::to_string(k), "corner coordinates must be finite and at most 1e60 in magnitude");
      corner_ids[corner] = static_cast<std::int32_t>(mesh.vertices.size());
      mesh.vertices.push_back(vertex);
    }
    mesh.triangles.push_back(corner_ids);
  }
  return mesh;
}

// Reads whitespace-separated tokens of an ASCII STL, tracking the line for errors.
class StlTokens {
 public:
  StlTokens(std::string_view text, const std::string& file) : text_(text), file_(file) {}

  bool at_end() {
    skip_space();
    return position_ == text_.size();
  }

  std::string_view next() {
    skip_space();
    const std::size_t start = position_;
    while (position_ < text_.size() && !is_space(text_[position_])) ++position_;
    return text_.substr(start, position_ - start);
  }

  void expect(std::string_view keyword) {
    const std::string_view token = next();
    if (token != keyword) fail("expected \"" + std::string(keyword) + "\", got " + quote(token));
  }

  double number() {
    const std::string_view token = next();
    double value = 0;
    const auto result = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty() || result.ec != std::errc() || result.ptr != token.data() + token.size() ||
        !std::isfinite(value))
      fail("expected a finite number, got " + quote(token));
    return value;
  }

  void skip_line() {
    while (position_ < text_.size() && text_[position_] != '\n') ++position_;
  }

  [[noreturn]] void fail(const std::string& problem) const {
    throw InputError(file_, "line " + std::to_string(line_), "malformed ASCII STL: " + problem);
  }

 private:
  static bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }
  static std::string quote(std::string_view token) {
    if (token.empty()) return "the end of the file";
    return "\"" + std::string(token.substr(0, 40)) + "\"";
  }
  void skip_space() {
    while (position_ < text_.size() && is_space(text_[position_])) {
      if (text_[position_] == '\n') ++line_;
      ++position_;
    }
  }

  std::string_view text_;
  const std::string& file_;
  std::size_t position_ = 0;
  int line_ = 1;
};

// solid NAME / facet normal x y z / outer loop / vertex x y z (3x) / endloop / endfacet / endsolid.
Mesh parse_ascii_stl(std::string_view text, const std::string& file, long long max_triangles) {
  Mesh mesh;
  StlTokens tokens(text, file);
  tokens.expect("solid");
  tokens.skip_line();  // the solid's name
  while (true) {
    const std::string_view keyword = tokens.next();
    if (keyword == "endsolid") {
      tokens.skip_line();
      if (tokens.at_end()) break;
      tokens.expect("solid");  // files may hold several solids
      tokens.skip_line();
      continue;
    }
    if (keyword != "facet")
      tokens.fail("expected \"facet\" or \"endsolid\", got " +
                  (keyword.empty() ? std::string("the end of the file") : "\"" + std::string(keyword.substr(0, 40)) + "\""));
    check_triangle_limit(static_cast<long long>(mesh.triangles.size()) + 1, max_triangles, file);
    tokens.expect("normal");
    for (int axis = 0; axis < 3; ++axis) tokens.number();  // recomputed from the corners
    tokens.expect("outer");
    tokens.expect("loop");
    std::array<std::int32_t, 3> corner_ids{};
    for (int corner = 0; corner < 3; ++corner) {
      tokens.expect("vertex");
      Eigen::Vector3d vertex;
      for (int axis = 0; axis < 3; ++axis) vertex[axis] = tokens.number();
      if (!is_valid_vertex(vertex)) tokens.fail("vertex coordinates must be at most 1e60 in magnitude");
      corner_ids[corner] = static_cast<std::int32_t>(mesh.vertices.size());
      mesh.vertices.push_back(vertex);
    }
    mesh.triangles.push_back(corner_ids);
    tokens.expect("endloop");
    tokens.expect("endfacet");
  }
  return mesh;
}

bool starts_with_solid(std::string_view bytes) {
  const std::size_t start = bytes.find_first_not_of(" \t\r\n");
  return start != std::string_view::npos && bytes.substr(start, 5) == "solid";
}

// tinyobjloader's error text can run over several lines; keep the first.
std::string first_line(std::string message) {
  if (auto newline = message.find_first_of("\r\n"); newline != std::string::npos) message.resize(newline);
  return message;
}

std::string lower_extension(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return extension;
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

Mesh parse_ply(std::string_view bytes, const std::string& file, const LoadLimits& limits) {
  Assimp::Importer importer;
  // Triangulate only: no welding, no reordering, so triangle k is the file's face k.
  const aiScene* scene = importer.ReadFileFromMemory(bytes.data(), bytes.size(), aiProcess_Triangulate, "ply");
  if (scene == nullptr)
    throw InputError(file, "", "malformed PLY: " + first_line(importer.GetErrorString()));
  Mesh mesh;
  long long count = 0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) count += scene->mMeshes[m]->mNumFaces;
  check_triangle_limit(count, limits.max_triangles, file);
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh& part = *scene->mMeshes[m];
    const auto first_vertex = static_cast<std::int32_t>(mesh.vertices.size());
    for (unsigned k = 0; k < part.mNumVertices; ++k) {
      const aiVector3D& p = part.mVertices[k];
      const Eigen::Vector3d vertex(p.x, p.y, p.z);
      if (!is_valid_vertex(vertex))
        throw InputError(file, "vertex " + std::to_string(k), "coordinates must be finite and at most 1e60 in magnitude");
      mesh.vertices.push_back(vertex);
    }
    for (unsigned k = 0; k < part.mNumFaces; ++k) {
      const aiFace& face = part.mFaces[k];
      if (face.mNumIndices != 3) continue;  // points and lines have no area to hit
      std::array<std::int32_t, 3> corner_ids{};
      for (int corner = 0; corner < 3; ++corner) {
        if (face.mIndices[corner] >= part.mNumVertices)
          throw InputError(file, "face " + std::to_string(k), "refers to a missing vertex");
        corner_ids[corner] = first_vertex + static_cast<std::int32_t>(face.mIndices[corner]);
      }
      mesh.triangles.push_back(corner_ids);
    }
  }
  return mesh;
}

Mesh parse_stl(std::string_view bytes, const std::string& file, const LoadLimits& limits) {
  if (bytes.size() >= stl_header_bytes) {
    std::uint32_t count = 0;
    std::memcpy(&count, bytes.data() + 80, sizeof count);
    const std::uint64_t expected = stl_header_bytes + std::uint64_t{count} * stl_triangle_bytes;
    if (expected == bytes.size()) {
      check_triangle_limit(count, limits.max_triangles, file);
      return parse_binary_stl(bytes, count, file);
    }
    if (!starts_with_solid(bytes))
      throw InputError(file, "", "binary STL header says " + std::to_string(count) +
                                     " triangles (" + std::to_string(expected) +
                                     " bytes) but the file has " + std::to_string(bytes.size()) +
                                     " bytes: truncated or not an STL file");
  } else if (!starts_with_solid(bytes)) {
    throw InputError(file, "", "not an STL file: " + std::to_string(bytes.size()) +
                                   " bytes is too short for a binary STL and it does not start with \"solid\"");
  }
  return parse_ascii_stl(bytes, file, limits.max_triangles);
}

Mesh load_stl(const std::filesystem::path& path, const LoadLimits& limits) {
  return parse_stl(read_file(path, limits), path.string(), limits);
}

Mesh load_mesh(const std::filesystem::path& path, const LoadLimits& limits) {
  const std::string extension = lower_extension(path);
  if (extension == ".stl") return load_stl(path, limits);
  if (extension == ".obj") return parse_obj(read_file(path, limits), path.string(), limits);
  if (extension == ".ply") return parse_ply(read_file(path, limits), path.string(), limits);
  throw InputError(path.string(), "", "unknown mesh format \"" + extension + "\" (expected .stl, .obj or .ply)");
}

void save_stl(const Mesh& mesh, const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path.string(), "", "cannot be written (" + std::string(std::strerror(errno)) + ")");
  const std::string header(80, ' ');
  out.write(header.data(), 80);
  const auto count = static_cast<std::uint32_t>(mesh.triangles.size());
  out.write(reinterpret_cast<const char*>(&count), sizeof count);
  for (const auto& corner : mesh.triangles) {
    float record[12] = {};  // the normal stays zero: readers recompute it
    for (int k = 0; k < 3; ++k)
      for (int axis = 0; axis < 3; ++axis)
        record[3 + 3 * k + axis] = static_cast<float>(mesh.vertices[corner[k]][axis]);
    out.write(reinterpret_cast<const char*>(record), sizeof record);
    const std::uint16_t attributes = 0;
    out.write(reinterpret_cast<const char*>(&attributes), sizeof attributes);
  }
  if (!out) throw InputError(path.string(), "", "write failed");
}

}  // namespace raycast
