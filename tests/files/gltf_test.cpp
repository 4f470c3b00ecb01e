// glTF 2.0 meshes (issue 11): files written here by hand (JSON with a base64 buffer, and
// the binary .glb container), node transforms, primitive modes, and bad files.

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "raycast/error.h"
#include "raycast/mesh_io.h"
#include "raycast/scene_io.h"
#include "support/test_support.h"

namespace raycast {
namespace {

namespace fs = std::filesystem;
using testing::TemporaryFolder;

std::string base64(const std::string& bytes) {
  static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string text;
  for (std::size_t k = 0; k < bytes.size(); k += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - k);  // bytes in this group
    std::uint32_t group = 0;
    for (std::size_t b = 0; b < 3; ++b)
      group = (group << 8) | (b < n ? static_cast<unsigned char>(bytes[k + b]) : 0u);
    for (std::size_t d = 0; d < 4; ++d) text += d <= n ? digits[(group >> (18 - 6 * d)) & 63] : '=';
  }
  return text;
}

// The buffer of the test files: four corners of a unit square (float32), then the
// indices 0 1 2, 0 2 3 (uint16).
std::string square_buffer() {
  const float corners[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const std::uint16_t indices[6] = {0, 1, 2, 0, 2, 3};
  std::string bytes(reinterpret_cast<const char*>(corners), sizeof corners);
  bytes.append(reinterpret_cast<const char*>(indices), sizeof indices);
  return bytes;
}

// A glTF document over square_buffer(): `nodes` and `scenes` as given, mesh 0 the
// indexed square, mesh 1 a triangle strip over the four corners, mesh 2 lines.
std::string gltf_json(const std::string& nodes, const std::string& buffer_uri, const std::string& extra = "",
                      const std::string& position_accessor = R"({"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"})") {
  return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], )" + nodes + R"(,
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]},
               {"primitives": [{"attributes": {"POSITION": 0}, "mode": 5}]},
               {"primitives": [{"attributes": {"POSITION": 0}, "mode": 1}]}],
    "accessors": [)" + position_accessor + R"(,
                  {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}],
    "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                    {"buffer": 0, "byteOffset": 48, "byteLength": 12}],
    "buffers": [{"byteLength": 60)" + (buffer_uri.empty() ? std::string() : R"(, "uri": ")" + buffer_uri + "\"") + "}]" + extra + "}";
}

std::string data_uri() { return "data:application/octet-stream;base64," + base64(square_buffer()); }

// The binary container: 12-byte header, a JSON chunk and a BIN chunk, each padded to 4 bytes.
std::string glb(std::string json, std::string bin) {
  json.append((4 - json.size() % 4) % 4, ' ');
  bin.append((4 - bin.size() % 4) % 4, '\0');
  auto u32 = [](std::uint32_t value) { return std::string(reinterpret_cast<const char*>(&value), 4); };
  return "glTF" + u32(2) + u32(static_cast<std::uint32_t>(12 + 8 + json.size() + 8 + bin.size())) +
         u32(static_cast<std::uint32_t>(json.size())) + "JSON" + json + u32(static_cast<std::uint32_t>(bin.size())) +
         "BIN" + std::string(1, '\0') + bin;
}

Mesh load_text(const TemporaryFolder& folder, const std::string& name, const std::string& text) {
  return load_mesh(folder.write(name, text));
}

std::string load_error(const TemporaryFolder& folder, const std::string& name, const std::string& text) {
  try {
    load_text(folder, name, text);
  } catch (const InputError& error) {
    return error.what();
  }
  return "no error";
}

TEST(Gltf, IndexedTrianglesAsStored) {
  TemporaryFolder folder;
  const Mesh mesh = load_text(folder, "square.gltf", gltf_json(R"("nodes": [{"mesh": 0}])", data_uri()));
  ASSERT_EQ(mesh.vertices.size(), 4u);
  EXPECT_EQ(mesh.vertices[2], Eigen::Vector3d(1, 1, 0));
  ASSERT_EQ(mesh.triangles.size(), 2u);
  EXPECT_EQ(mesh.triangles[0], (std::array<std::int32_t, 3>{0, 1, 2}));
  EXPECT_EQ(mesh.triangles[1], (std::array<std::int32_t, 3>{0, 2, 3}));
}

// Node 0 (translation) has children 1 (scale, mesh 0) and 2 (matrix, strip mesh 1);
// node 3, a second root, turns mesh 0 a quarter about z; node 4 (lines) is skipped.
const std::string node_tree = R"("nodes": [
    {"translation": [10, 20, 30], "children": [1, 2]},
    {"scale": [2, 3, 4], "mesh": 0},
    {"matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 5,6,7,1], "mesh": 1},
    {"rotation": [0, 0, 0.7071067811865476, 0.7071067811865476], "mesh": 0, "children": [4]},
    {"mesh": 2}])";

void expect_node_tree_mesh(const Mesh& mesh) {
  // Document order: node 1's square, node 2's strip (2 triangles), node 3's square.
  ASSERT_EQ(mesh.vertices.size(), 12u);
  ASSERT_EQ(mesh.triangles.size(), 6u);
  // Node 1: scaled, then translated by its parent.
  EXPECT_EQ(mesh.vertices[2], Eigen::Vector3d(12, 23, 30));
  // Node 2: its matrix translates by (5, 6, 7), then the parent's translation.
  EXPECT_EQ(mesh.vertices[4 + 1], Eigen::Vector3d(16, 26, 37));
  // Strip: the second triangle is turned round to keep the winding (1, 3, 2 → 2, 1, 3 order of the spec).
  EXPECT_EQ(mesh.triangles[2], (std::array<std::int32_t, 3>{4, 5, 6}));
  EXPECT_EQ(mesh.triangles[3], (std::array<std::int32_t, 3>{6, 5, 7}));
  // Node 3: (1, 0, 0) turned a quarter about z is (0, 1, 0).
  EXPECT_NEAR(mesh.vertices[8 + 1].x(), 0, 1e-15);
  EXPECT_NEAR(mesh.vertices[8 + 1].y(), 1, 1e-15);
  EXPECT_EQ(mesh.triangles[5], (std::array<std::int32_t, 3>{8, 10, 11}));
}

TEST(Gltf, NodeTransformsJoinedInDocumentOrder) {
  TemporaryFolder folder;
  const std::string scene = R"(, "scenes": [{"nodes": [0, 3]}])";
  std::string text = gltf_json(node_tree, data_uri());
  text.replace(text.find(R"("scenes": [{"nodes": [0]}], )"), 28, "");
  text.insert(text.size() - 1, scene);
  expect_node_tree_mesh(load_text(folder, "tree.gltf", text));

  // The same document as a .glb with its buffer in the BIN chunk.
  std::string json = gltf_json(node_tree, "");
  json.replace(json.find(R"("scenes": [{"nodes": [0]}], )"), 28, "");
  json.insert(json.size() - 1, scene);
  expect_node_tree_mesh(load_text(folder, "tree.glb", glb(json, square_buffer())));
}

TEST(Gltf, ExternalBufferBesideTheFileAndSceneSoup) {
  TemporaryFolder folder;
  folder.write("square.bin", square_buffer());
  folder.write("square.gltf", gltf_json(R"("nodes": [{"mesh": 0}])", "square.bin"));
  EXPECT_EQ(load_mesh(folder.path() / "square.gltf").triangles.size(), 2u);
  const fs::path scene = folder.write("scene.json", R"({"camera": {"type": "perspective", "focal_length": 1,
      "eye": [0.5,0.5,3], "up": [0,1,0], "look": [0,0,-1], "width": 1, "height": 1},
      "objects": [{"type": "soup", "mesh": "square.gltf"}]})");
  EXPECT_EQ(count_triangles(load_scene(scene)), 2u);
}

TEST(Gltf, BadFilesNameTheFileTheFieldAndTheProblem) {
  TemporaryFolder folder;
  const std::string square_node = R"("nodes": [{"mesh": 0}])";
  struct Case {
    std::string name, text, expected;
  } cases[] = {
      {"malformed.gltf", "{\"asset\": ", "malformed glTF"},
      {"truncated.glb", glb(gltf_json(square_node, ""), square_buffer()).substr(0, 40), "malformed glTF binary"},
      {"no-scene.gltf", R"({"asset": {"version": "2.0"}, "meshes": []})", "scenes: no scene to take meshes from"},
      {"bad-node.gltf", gltf_json(R"("nodes": [{"children": [7]}])", data_uri()), "nodes[0].children: refers to node 7 of 1"},
      {"cycle.gltf", gltf_json(R"("nodes": [{"children": [1]}, {"children": [0]}])", data_uri()), "appears twice"},
      {"bad-mesh.gltf", gltf_json(R"("nodes": [{"mesh": 9}])", data_uri()), "nodes[0].mesh: refers to mesh 9 of 3"},
      {"nan-matrix.gltf", gltf_json(R"("nodes": [{"mesh": 0, "scale": [1, 1e400, 1]}])", data_uri()), ""},
      {"int-positions.gltf",
       gltf_json(square_node, data_uri(), "", R"({"bufferView": 0, "componentType": 5125, "count": 4, "type": "VEC3"})"),
       "meshes[0].primitives[0].attributes.POSITION: must be a VEC3 of FLOAT"},
      {"too-many.gltf",
       gltf_json(square_node, data_uri(), "", R"({"bufferView": 0, "componentType": 5126, "count": 5, "type": "VEC3"})"),
       "run past the end of bufferViews[0]"},
      {"missing-bin.gltf", gltf_json(square_node, "nowhere.bin"), "malformed glTF"},
  };
  for (const Case& c : cases) {
    const std::string message = load_error(folder, c.name, c.text);
    EXPECT_NE(message.find(c.name), std::string::npos) << message;
    EXPECT_NE(message, "no error") << c.name;
    EXPECT_NE(message.find(c.expected), std::string::npos) << c.name << ": " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
  // An index past the vertices.
  std::string buffer = square_buffer();
  buffer[48 + 10] = 9;
  const std::string message = load_error(folder, "bad-index.gltf",
                                         gltf_json(square_node, "data:application/octet-stream;base64," + base64(buffer)));
  EXPECT_NE(message.find("meshes[0].primitives[0].indices: index 9 at 5 refers past the 4 vertices"), std::string::npos)
      << message;
}

}  // namespace
}  // namespace raycast
