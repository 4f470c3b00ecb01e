// The PLY reader: ASCII and binary, any scalar types, polygons, skipped elements, errors.

#include <gtest/gtest.h>

#include <bit>
#include <cstring>

#include "raycast/error.h"
#include "raycast/mesh_io.h"
#include "support/test_support.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

Vector3d corner(const Mesh& mesh, int triangle, int k) { return mesh.vertices[mesh.triangles[triangle][k]]; }

const std::string ascii_header =
    "ply\nformat ascii 1.0\ncomment made by hand\n"
    "element vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\n"
    "element edge 1\nproperty int vertex1\nproperty int vertex2\n"
    "element face 2\nproperty list uchar int vertex_indices\nproperty float quality\nend_header\n";

TEST(Ply, AsciiKeepsDoublesAndFileOrder) {
  const Mesh mesh = parse_ply(ascii_header +
                                  "0.1 0 0 255\n1 0 0 0\n1 1 0 0\n0 1 0.3 7\n"
                                  "0 1\n"
                                  "3 0 1 2 0.5\n3 0 2 3 1\n",
                              "x.ply");
  ASSERT_EQ(mesh.triangles.size(), 2u);
  EXPECT_EQ(corner(mesh, 0, 0), Vector3d(0.1, 0, 0));  // exactly the double 0.1
  EXPECT_EQ(corner(mesh, 1, 2), Vector3d(0, 1, 0.3));
}

TEST(Ply, PolygonsBecomeFansAndShortFacesAreSkipped) {
  const Mesh mesh = parse_ply(ascii_header +
                                  "0 0 0 0\n1 0 0 0\n1 1 0 0\n0 1 0 0\n"
                                  "0 1\n"
                                  "4 0 1 2 3 0\n2 0 1 0\n",
                              "x.ply");
  ASSERT_EQ(mesh.triangles.size(), 2u);
  EXPECT_EQ(mesh.triangles[0], (std::array<std::int32_t, 3>{0, 1, 2}));
  EXPECT_EQ(mesh.triangles[1], (std::array<std::int32_t, 3>{0, 2, 3}));
}

template <typename T>
void append(std::string& bytes, T value, bool big_endian) {
  auto raw = std::bit_cast<std::array<char, sizeof(T)>>(value);
  if (big_endian) std::reverse(raw.begin(), raw.end());
  bytes.append(raw.data(), raw.size());
}

std::string binary_ply(bool big_endian) {
  std::string bytes = std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
                      " 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty double z\n"
                      "element face 1\nproperty list uchar uint vertex_indices\nend_header\n";
  const float xy[3][2] = {{0, 0}, {1, 0}, {0, 1}};
  for (int k = 0; k < 3; ++k) {
    append(bytes, xy[k][0], big_endian);
    append(bytes, xy[k][1], big_endian);
    append(bytes, 0.1 * k, big_endian);
  }
  append(bytes, std::uint8_t{3}, big_endian);
  for (std::uint32_t k : {2u, 1u, 0u}) append(bytes, k, big_endian);
  return bytes;
}

TEST(Ply, BinaryLittleAndBigEndian) {
  for (bool big_endian : {false, true}) {
    const Mesh mesh = parse_ply(binary_ply(big_endian), "x.ply");
    ASSERT_EQ(mesh.triangles.size(), 1u) << big_endian;
    EXPECT_EQ(mesh.triangles[0], (std::array<std::int32_t, 3>{2, 1, 0}));
    EXPECT_EQ(corner(mesh, 0, 0), Vector3d(0, 1, 0.2));
    EXPECT_EQ(corner(mesh, 0, 1), Vector3d(1, 0, 0.1));
  }
}

TEST(Ply, LoadsFromFileByExtension) {
  testing::TemporaryFolder folder;
  const auto path = folder.write("part.PLY", binary_ply(false));
  EXPECT_EQ(load_mesh(path).triangles.size(), 1u);
}

TEST(Ply, EmptyMeshLoads) {
  const Mesh mesh = parse_ply("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                              "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n",
                              "x.ply");
  EXPECT_TRUE(mesh.triangles.empty());
}

void expect_error(const std::string& bytes, const std::string& part) {
  try {
    parse_ply(bytes, "bad.ply");
    ADD_FAILURE() << "no error for: " << bytes.substr(0, 200);
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find(part), std::string::npos) << error.what();
    EXPECT_EQ(error.file(), "bad.ply");
  }
}

TEST(Ply, BadFilesGetMessages) {
  const std::string vertex3 = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
  const std::string face1 = "element face 1\nproperty list uchar int vertex_indices\n";
  expect_error("PLY\n", "does not start with a \"ply\" line");
  expect_error("ply\nformat ascii 1.0\n" + vertex3, "no \"end_header\"");
  expect_error("ply\n" + vertex3 + "end_header\n", "no \"format\" line");
  expect_error("ply\nformat ascii 2.0\nend_header\n", "format");
  expect_error("ply\nformat ebcdic 1.0\nend_header\n", "unknown format");
  expect_error("ply\nformat ascii 1.0\nproperty float x\nend_header\n", "a property before any element");
  expect_error("ply\nformat ascii 1.0\nelement vertex 1\nproperty flaot x\nend_header\n", "unknown property type \"flaot\"");
  expect_error("ply\nformat ascii 1.0\nelement vertex many\nend_header\n", "header line 3");
  expect_error("ply\nformat ascii 1.0\nbogus\nend_header\n", "unknown header keyword");
  expect_error("ply\nformat ascii 1.0\n" + vertex3 + face1 + "end_header\n0 0 0\n1 0 0\n", "unexpected end of data");
  expect_error("ply\nformat ascii 1.0\n" + vertex3 + face1 + "end_header\n0 0 0\n1 0 zero\n0 1 0\n3 0 1 2\n",
               "element vertex 1");
  expect_error("ply\nformat ascii 1.0\n" + vertex3 + face1 + "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n",
               "refers to vertex 9 of 3");
  expect_error("ply\nformat ascii 1.0\n" + vertex3 + face1 + "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n",
               "expected an integer");
  expect_error("ply\nformat ascii 1.0\n" + vertex3 + face1 + "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 1e300\n",
               "expected an integer of the declared type");
  expect_error("ply\nformat ascii 1.0\n" + vertex3 + "element face 1\nproperty list uchar float vertex_indices\n" +
                   "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
               "vertex_indices must have an integer type");
  expect_error("ply\nformat ascii 1.0\n" + vertex3 + face1 + "end_header\n0 0 0\n1 0 1e70\n0 1 0\n3 0 1 2\n",
               "at most 1e60");
  expect_error("ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nend_header\n0\n", "no x, y and z");
  // A count far beyond the data runs out of data, not memory.
  expect_error("ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
               "property float y\nproperty float z\nend_header\n\x01\x02",
               "unexpected end of data");
}

TEST(Ply, TriangleLimitIsChecked) {
  LoadLimits limits;
  limits.max_triangles = 1;
  EXPECT_THROW(parse_ply(ascii_header + "0 0 0 0\n1 0 0 0\n1 1 0 0\n0 1 0 0\n0 1\n3 0 1 2 0\n3 0 2 3 0\n", "x.ply", limits),
               InputError);
}

}  // namespace
}  // namespace raycast
