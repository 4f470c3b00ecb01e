// glTF 2.0 meshes (.gltf JSON, .glb binary) through tinygltf: every triangle primitive
// of every mesh that the default scene's node tree places, with its node's transform
// applied, joined in document order (scene roots in order, each node before its children).

#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>

#include <Eigen/Geometry>

#include "mesh_checks.h"
#include "raycast/error.h"
#include "raycast/mesh_io.h"

namespace raycast {

using detail::check_triangle_limit;
using detail::is_valid_vertex;

namespace {

// What the file callbacks may read: external buffers beside the glTF file, within the limit.
struct FileAccess {
  std::filesystem::path folder;  // empty: external files are refused (bytes given in memory)
  std::int64_t max_bytes;
};

bool file_exists(const std::string& path, void* context) {
  const auto* access = static_cast<const FileAccess*>(context);
  std::error_code error;
  return !access->folder.empty() && std::filesystem::is_regular_file(path, error);
}

// tinygltf's own expansion runs wordexp, a shell expansion: never on untrusted names.
std::string keep_path(const std::string& path, void*) { return path; }

bool read_whole_file(std::vector<unsigned char>* out, std::string* error, const std::string& path, void* context) {
  const auto* access = static_cast<const FileAccess*>(context);
  std::error_code status;
  if (access->folder.empty() || !std::filesystem::is_regular_file(path, status)) {
    *error = path + ": not a regular file";
    return false;
  }
  const auto size = std::filesystem::file_size(path, status);
  if (status || size > static_cast<std::uintmax_t>(access->max_bytes)) {
    *error = path + ": larger than the limit of " + std::to_string(access->max_bytes) +
             " bytes per mesh file (raise it with --max-mesh-bytes)";
    return false;
  }
  std::ifstream in(path, std::ios::binary);
  out->resize(size);
  if (!in.read(reinterpret_cast<char*>(out->data()), static_cast<std::streamsize>(size))) {
    *error = path + ": cannot be read";
    return false;
  }
  return true;
}

bool refuse_write(std::string* error, const std::string&, const std::vector<unsigned char>&, void*) {
  *error = "writing is not allowed";
  return false;
}

// Images are not needed for geometry; they are not decoded at all.
bool skip_image(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;
}

std::string first_line(std::string message) {
  if (auto newline = message.find_first_of("\r\n"); newline != std::string::npos) message.resize(newline);
  return message;
}

// An accessor's elements, checked to lie inside their buffer.
struct AccessorView {
  const unsigned char* data;
  std::size_t stride;
  std::size_t count;
  int component_type;
};

class GltfReader {
 public:
  GltfReader(const tinygltf::Model& model, std::string file, const LoadLimits& limits)
      : model_(model), file_(std::move(file)), limits_(limits) {}

  Mesh read() {
    const std::vector<Placement> placements = place_meshes();
    // Count first, so that the limits are checked before anything large is allocated.
    long long triangles = 0, vertices = 0;
    for (const Placement& placement : placements)
      for (std::size_t k = 0; k < model_.meshes[placement.mesh].primitives.size(); ++k) {
        const std::string path = primitive_path(placement.mesh, k);
        const tinygltf::Primitive& primitive = model_.meshes[placement.mesh].primitives[k];
        if (!is_triangles(primitive, path)) continue;
        const AccessorView positions = position_view(primitive, path);
        const std::size_t corners = primitive.indices >= 0 ? index_view(primitive.indices, path + ".indices").count : positions.count;
        triangles += triangle_count(primitive.mode, corners, path);
        vertices += static_cast<long long>(positions.count);
        check_triangle_limit(triangles, limits_.max_triangles, file_);
        if (vertices > std::numeric_limits<std::int32_t>::max() || vertices > 3 * limits_.max_triangles + 3)
          throw InputError(file_, path, "the placed meshes have " + std::to_string(vertices) +
                                            " vertices, more than 3 per allowed triangle (raise --max-triangles)");
      }
    Mesh mesh;
    mesh.vertices.reserve(vertices);
    mesh.triangles.reserve(triangles);
    for (const Placement& placement : placements)
      for (std::size_t k = 0; k < model_.meshes[placement.mesh].primitives.size(); ++k)
        append_primitive(mesh, model_.meshes[placement.mesh].primitives[k], placement.transform,
                         primitive_path(placement.mesh, k));
    return mesh;
  }

 private:
  // A mesh as a node places it: the node's world transform.
  struct Placement {
    int mesh;
    Eigen::Matrix4d transform;
  };

  [[noreturn]] void fail(const std::string& field, const std::string& problem) const {
    throw InputError(file_, field, problem);
  }

  static std::string primitive_path(int mesh, std::size_t primitive) {
    return "meshes[" + std::to_string(mesh) + "].primitives[" + std::to_string(primitive) + "]";
  }

  // The nodes of the default scene (or the first scene when none is named), depth first
  // in document order, with their world transforms.
  std::vector<Placement> place_meshes() const {
    if (model_.scenes.empty()) fail("scenes", "no scene to take meshes from");
    const int scene = model_.defaultScene >= 0 ? model_.defaultScene : 0;
    if (static_cast<std::size_t>(scene) >= model_.scenes.size())
      fail("scene", "refers to scene " + std::to_string(scene) + " of " + std::to_string(model_.scenes.size()));
    std::vector<bool> visited(model_.nodes.size(), false);
    std::vector<Placement> placements;
    // An explicit stack: a deep node chain cannot overflow the call stack.
    std::vector<std::pair<int, Eigen::Matrix4d>> stack;
    const std::vector<int>& roots = model_.scenes[scene].nodes;
    const std::string roots_path = "scenes[" + std::to_string(scene) + "].nodes";
    for (auto root = roots.rbegin(); root != roots.rend(); ++root) stack.emplace_back(check_node(*root, roots_path), Eigen::Matrix4d::Identity());
    while (!stack.empty()) {
      const auto [index, parent] = stack.back();
      stack.pop_back();
      const std::string path = "nodes[" + std::to_string(index) + "]";
      if (visited[index]) fail(path, "appears twice in the scene's node tree (a cycle or a shared child)");
      visited[index] = true;
      const tinygltf::Node& node = model_.nodes[index];
      const Eigen::Matrix4d transform = parent * local_transform(node, path);
      if (node.mesh >= 0) {
        if (static_cast<std::size_t>(node.mesh) >= model_.meshes.size())
          fail(path + ".mesh", "refers to mesh " + std::to_string(node.mesh) + " of " + std::to_string(model_.meshes.size()));
        placements.push_back({node.mesh, transform});
      }
      for (auto child = node.children.rbegin(); child != node.children.rend(); ++child)
        stack.emplace_back(check_node(*child, path + ".children"), transform);
    }
    return placements;
  }

  int check_node(int index, const std::string& path) const {
    if (index < 0 || static_cast<std::size_t>(index) >= model_.nodes.size())
      fail(path, "refers to node " + std::to_string(index) + " of " + std::to_string(model_.nodes.size()));
    return index;
  }

  // The node's matrix, or translation * rotation * scale (glTF's TRS order).
  Eigen::Matrix4d local_transform(const tinygltf::Node& node, const std::string& path) const {
    auto check = [&](const std::vector<double>& values, std::size_t size, const char* name) {
      if (!values.empty() && values.size() != size)
        fail(path + "." + name, "must have " + std::to_string(size) + " numbers, got " + std::to_string(values.size()));
      for (const double value : values)
        if (!std::isfinite(value) || std::abs(value) > max_coordinate)
          fail(path + "." + name, "must hold finite numbers of magnitude at most 1e60");
    };
    check(node.matrix, 16, "matrix");
    check(node.translation, 3, "translation");
    check(node.rotation, 4, "rotation");
    check(node.scale, 3, "scale");
    if (!node.matrix.empty()) return Eigen::Map<const Eigen::Matrix4d>(node.matrix.data());  // column-major, as glTF
    Eigen::Affine3d transform = Eigen::Affine3d::Identity();
    if (!node.translation.empty()) transform.translate(Eigen::Vector3d(node.translation[0], node.translation[1], node.translation[2]));
    if (!node.rotation.empty()) {
      // glTF stores the unit quaternion as x, y, z, w.
      const Eigen::Quaterniond rotation(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);
      if (!(rotation.squaredNorm() > 0)) fail(path + ".rotation", "must be a non-zero quaternion");
      transform.rotate(rotation.normalized());
    }
    if (!node.scale.empty()) transform.scale(Eigen::Vector3d(node.scale[0], node.scale[1], node.scale[2]));
    return transform.matrix();
  }

  // Triangles, strips and fans are read; points and lines have no surface and are skipped.
  bool is_triangles(const tinygltf::Primitive& primitive, const std::string& path) const {
    const int mode = primitive.mode < 0 ? TINYGLTF_MODE_TRIANGLES : primitive.mode;
    if (mode == TINYGLTF_MODE_TRIANGLES || mode == TINYGLTF_MODE_TRIANGLE_STRIP || mode == TINYGLTF_MODE_TRIANGLE_FAN)
      return true;
    if (mode >= TINYGLTF_MODE_POINTS && mode <= TINYGLTF_MODE_LINE_STRIP) return false;
    fail(path + ".mode", "unknown primitive mode " + std::to_string(primitive.mode));
  }

  long long triangle_count(int mode, std::size_t corners, const std::string& path) const {
    if (mode == TINYGLTF_MODE_TRIANGLE_STRIP || mode == TINYGLTF_MODE_TRIANGLE_FAN)
      return corners < 3 ? 0 : static_cast<long long>(corners - 2);
    if (corners % 3 != 0) fail(path, std::to_string(corners) + " corners do not make whole triangles");
    return static_cast<long long>(corners / 3);
  }

  AccessorView accessor_view(int index, const std::string& path) const {
    if (index < 0 || static_cast<std::size_t>(index) >= model_.accessors.size())
      fail(path, "refers to accessor " + std::to_string(index) + " of " + std::to_string(model_.accessors.size()));
    const tinygltf::Accessor& accessor = model_.accessors[index];
    const std::string at = path + " (accessors[" + std::to_string(index) + "])";
    if (accessor.sparse.isSparse) fail(at, "sparse accessors are not supported");
    if (accessor.bufferView < 0 || static_cast<std::size_t>(accessor.bufferView) >= model_.bufferViews.size())
      fail(at + ".bufferView", "refers to buffer view " + std::to_string(accessor.bufferView) + " of " +
                                   std::to_string(model_.bufferViews.size()));
    const tinygltf::BufferView& view = model_.bufferViews[accessor.bufferView];
    const std::string view_path = "bufferViews[" + std::to_string(accessor.bufferView) + "]";
    if (view.buffer < 0 || static_cast<std::size_t>(view.buffer) >= model_.buffers.size())
      fail(view_path + ".buffer", "refers to buffer " + std::to_string(view.buffer) + " of " + std::to_string(model_.buffers.size()));
    const std::size_t buffer_size = model_.buffers[view.buffer].data.size();
    if (view.byteOffset > buffer_size || view.byteLength > buffer_size - view.byteOffset)
      fail(view_path, "bytes " + std::to_string(view.byteOffset) + " + " + std::to_string(view.byteLength) +
                          " run past the end of buffer " + std::to_string(view.buffer) + " (" + std::to_string(buffer_size) + " bytes)");
    const int component = tinygltf::GetComponentSizeInBytes(static_cast<std::uint32_t>(accessor.componentType));
    const int components = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(accessor.type));
    if (component <= 0 || components <= 0) fail(at, "unknown component type or element type");
    const std::size_t element = static_cast<std::size_t>(component) * components;
    const std::size_t stride = view.byteStride == 0 ? element : view.byteStride;
    if (stride < element || stride > 252 || stride % component != 0)
      fail(view_path + ".byteStride", std::to_string(view.byteStride) + " does not fit elements of " + std::to_string(element) + " bytes");
    // count <= byteLength keeps every product below within 64 bits.
    if (accessor.byteOffset > view.byteLength || accessor.count > view.byteLength ||
        (accessor.count > 0 && accessor.byteOffset + stride * (accessor.count - 1) + element > view.byteLength))
      fail(at, std::to_string(accessor.count) + " elements from byte " + std::to_string(accessor.byteOffset) +
                   " run past the end of " + view_path + " (" + std::to_string(view.byteLength) + " bytes)");
    return {model_.buffers[view.buffer].data.data() + view.byteOffset + accessor.byteOffset, stride, accessor.count,
            accessor.componentType};
  }

  AccessorView position_view(const tinygltf::Primitive& primitive, const std::string& path) const {
    const auto found = primitive.attributes.find("POSITION");
    if (found == primitive.attributes.end()) fail(path + ".attributes", "missing POSITION");
    const std::string at = path + ".attributes.POSITION";
    const AccessorView view = accessor_view(found->second, at);
    const tinygltf::Accessor& accessor = model_.accessors[found->second];
    if (accessor.type != TINYGLTF_TYPE_VEC3 || accessor.componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
      fail(at, "must be a VEC3 of FLOAT (5126)");
    return view;
  }

  AccessorView index_view(int index, const std::string& path) const {
    const AccessorView view = accessor_view(index, path);
    const tinygltf::Accessor& accessor = model_.accessors[index];
    if (accessor.type != TINYGLTF_TYPE_SCALAR ||
        (view.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
         view.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
         view.component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT))
      fail(path, "must be a SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT");
    return view;
  }

  static std::uint32_t read_index(const AccessorView& view, std::size_t k) {
    const unsigned char* at = view.data + k * view.stride;
    if (view.component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) return at[0];
    if (view.component_type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
      std::uint16_t value;
      std::memcpy(&value, at, 2);
      return value;
    }
    std::uint32_t value;
    std::memcpy(&value, at, 4);
    return value;
  }

  void append_primitive(Mesh& mesh, const tinygltf::Primitive& primitive, const Eigen::Matrix4d& transform,
                        const std::string& path) const {
    if (!is_triangles(primitive, path)) return;
    const AccessorView positions = position_view(primitive, path);
    const auto first = static_cast<std::int32_t>(mesh.vertices.size());
    for (std::size_t k = 0; k < positions.count; ++k) {
      float xyz[3];
      std::memcpy(xyz, positions.data + k * positions.stride, sizeof xyz);
      const Eigen::Vector4d placed = transform * Eigen::Vector4d(xyz[0], xyz[1], xyz[2], 1.0);
      const Eigen::Vector3d vertex = placed.head<3>();
      if (!is_valid_vertex(vertex))
        fail(path + ".attributes.POSITION", "vertex " + std::to_string(k) +
                                                " must be finite and at most 1e60 in magnitude once placed by its node");
      mesh.vertices.push_back(vertex);
    }
    // Corner k of the primitive: the k-th index, or the k-th vertex when there are no indices.
    std::optional<AccessorView> indices;
    if (primitive.indices >= 0) indices = index_view(primitive.indices, path + ".indices");
    const std::size_t corners = indices ? indices->count : positions.count;
    auto corner = [&](std::size_t k) {
      const std::uint32_t index = indices ? read_index(*indices, k) : static_cast<std::uint32_t>(k);
      if (index >= positions.count)
        fail(path + ".indices", "index " + std::to_string(index) + " at " + std::to_string(k) + " refers past the " +
                                    std::to_string(positions.count) + " vertices");
      return first + static_cast<std::int32_t>(index);
    };
    const int mode = primitive.mode < 0 ? TINYGLTF_MODE_TRIANGLES : primitive.mode;
    const long long count = triangle_count(mode, corners, path);
    for (long long t = 0; t < count; ++t) {
      const auto k = static_cast<std::size_t>(t);
      if (mode == TINYGLTF_MODE_TRIANGLES) {
        mesh.triangles.push_back({corner(3 * k), corner(3 * k + 1), corner(3 * k + 2)});
      } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        // Every other triangle of a strip is turned round to keep one winding (glTF 3.7.2.1).
        if (k % 2 == 0) mesh.triangles.push_back({corner(k), corner(k + 1), corner(k + 2)});
        else mesh.triangles.push_back({corner(k + 1), corner(k), corner(k + 2)});
      } else {
        mesh.triangles.push_back({corner(k + 1), corner(k + 2), corner(0)});
      }
    }
  }

  const tinygltf::Model& model_;
  std::string file_;
  LoadLimits limits_;
};

}  // namespace

Mesh parse_gltf(std::string_view bytes, const std::string& file, const std::filesystem::path& folder,
                const LoadLimits& limits) {
  FileAccess access{folder, limits.max_mesh_bytes};
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(skip_image, nullptr);
  loader.SetFsCallbacks({file_exists, keep_path, read_whole_file, refuse_write, &access});
  tinygltf::Model model;
  std::string error, warning;
  const bool binary = bytes.substr(0, 4) == "glTF";
  if (bytes.size() > std::numeric_limits<unsigned int>::max()) throw InputError(file, "", "too large for the glTF reader");
  const std::string base_dir = folder.empty() ? std::string() : folder.string();
  const bool loaded =
      binary ? loader.LoadBinaryFromMemory(&model, &error, &warning, reinterpret_cast<const unsigned char*>(bytes.data()),
                                           static_cast<unsigned int>(bytes.size()), base_dir)
             : loader.LoadASCIIFromString(&model, &error, &warning, bytes.data(), static_cast<unsigned int>(bytes.size()), base_dir);
  if (!loaded) {
    const std::string message = first_line(error);
    throw InputError(file, "", std::string(binary ? "malformed glTF binary (.glb): " : "malformed glTF: ") +
                                   (message.empty() ? std::string("unreadable") : message));
  }
  return GltfReader(model, file, limits).read();
}

}  // namespace raycast
