// Mesh loading: STL binary and ASCII, OBJ, PLY.

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>

#include <gtest/gtest.h>

#include "raycast/error.h"
#include "raycast/mesh_gen.h"
#include "raycast/mesh_io.h"
#include "support/test_support.h"

namespace raycast {
namespace {

using Eigen::Vector3d;
using testing::TemporaryFolder;

Vector3d corner(const Mesh& mesh, int triangle, int k) { return mesh.vertices[mesh.triangles[triangle][k]]; }

TEST(Stl, BinaryRoundTripKeepsOrderAndFloatCoordinates) {
  TemporaryFolder folder;
  const Mesh original = make_torus_knot(2, 3, 1, 0.2, 20, 6);
  save_stl(original, folder.path() / "knot.stl");
  const Mesh loaded = load_stl(folder.path() / "knot.stl");
  ASSERT_EQ(loaded.triangles.size(), original.triangles.size());
  for (std::size_t t = 0; t < original.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(corner(loaded, t, k), corner(original, t, k).cast<float>().cast<double>());
}

TEST(Stl, BinaryWhoseHeaderSaysSolidIsStillBinary) {
  std::string bytes = "solid but binary";
  bytes.resize(80, ' ');
  const std::uint32_t count = 1;
  bytes.append(reinterpret_cast<const char*>(&count), 4);
  float record[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0};
  bytes.append(reinterpret_cast<const char*>(record), sizeof record);
  bytes.append(2, '\0');
  const Mesh mesh = parse_stl(bytes, "x.stl");
  ASSERT_EQ(mesh.triangles.size(), 1u);
  EXPECT_EQ(corner(mesh, 0, 1), Vector3d(1, 0, 0));
}

TEST(Stl, AsciiWithSeveralSolidsAndExactDoubles) {
  const std::string text =
      "solid first part\n"
      "  facet normal 0 0 1\n    outer loop\n"
      "      vertex 0.1 0.2 0.3\n      vertex 1 0 0\n      vertex 0 1 0\n"
      "    endloop\n  endfacet\n"
      "endsolid first part\n"
      "solid second\n"
      "facet normal 0 0 0 outer loop vertex 0 0 1 vertex 1e-3 0 1 vertex 0 -2.5E2 1 endloop endfacet\n"
      "endsolid\n";
  const Mesh mesh = parse_stl(text, "x.stl");
  ASSERT_EQ(mesh.triangles.size(), 2u);
  EXPECT_EQ(corner(mesh, 0, 0), Vector3d(0.1, 0.2, 0.3));  // parsed as doubles, not floats
  EXPECT_EQ(corner(mesh, 1, 2), Vector3d(0, -250, 1));
}

TEST(Stl, EmptyMeshesLoad) {
  EXPECT_TRUE(parse_stl("solid empty\nendsolid empty\n", "x.stl").triangles.empty());
  std::string bytes(80, ' ');
  bytes.append(4, '\0');
  EXPECT_TRUE(parse_stl(bytes, "x.stl").triangles.empty());
}

TEST(Stl, TriangleLimitIsCheckedBeforeReading) {
  std::string bytes(80, ' ');
  const std::uint32_t count = 3;
  bytes.append(reinterpret_cast<const char*>(&count), 4);
  bytes.append(150, '\0');
  try {
    LoadLimits limits;
    limits.max_triangles = 2;
    parse_stl(bytes, "x.stl", limits);
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("3 triangles exceed the limit of 2"), std::string::npos) << error.what();
  }
}

TEST(Stl, NonFiniteCoordinatesAreRefused) {
  std::string bytes(80, ' ');
  const std::uint32_t count = 1;
  bytes.append(reinterpret_cast<const char*>(&count), 4);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  float record[12] = {0, 0, 0, nan, 0, 0, 1, 0, 0, 0, 1, 0};
  bytes.append(reinterpret_cast<const char*>(record), sizeof record);
  bytes.append(2, '\0');
  EXPECT_THROW(parse_stl(bytes, "x.stl"), InputError);
  EXPECT_THROW(parse_stl("solid x\nfacet normal 0 0 1\nouter loop\nvertex nan 0 0\n", "x.stl"), InputError);
}

// The bytes of a binary STL file.
std::string file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Corner c of triangle k of binary STL bytes, read straight from its record.
Vector3d record_corner(const std::string& bytes, std::size_t k, int c) {
  float xyz[3];
  std::memcpy(xyz, bytes.data() + 84 + 50 * k + 12 + 12 * c, sizeof xyz);
  return Vector3d(xyz[0], xyz[1], xyz[2]);
}

// What the reader must make of these corners (mesh_io.h), worked out here by a plain
// ordered map: within each block of stl_block_triangles triangles, one vertex per
// distinct coordinate bits, in order of first appearance; blocks end to end.
Mesh expected_block_vertices(const std::vector<std::array<Vector3d, 3>>& corners) {
  Mesh expected;
  std::map<std::array<std::uint64_t, 3>, std::int32_t> block;
  for (std::size_t k = 0; k < corners.size(); ++k) {
    if (k % stl_block_triangles == 0) block.clear();
    std::array<std::int32_t, 3> triangle{};
    for (int c = 0; c < 3; ++c) {
      std::array<std::uint64_t, 3> bits;
      std::memcpy(bits.data(), corners[k][c].data(), sizeof bits);
      const auto [place, is_new] = block.emplace(bits, static_cast<std::int32_t>(expected.vertices.size()));
      if (is_new) expected.vertices.push_back(corners[k][c]);
      triangle[c] = place->second;
    }
    expected.triangles.push_back(triangle);
  }
  return expected;
}

// The same triangles as ASCII STL, every coordinate written so that it reads back exactly.
std::string ascii_stl(const std::vector<std::array<Vector3d, 3>>& corners) {
  std::string text = "solid grid\n";
  char line[128];
  for (const auto& triangle : corners) {
    text += "facet normal 0 0 0\nouter loop\n";
    for (const Vector3d& c : triangle) {
      std::snprintf(line, sizeof line, "vertex %.17g %.17g %.17g\n", c.x(), c.y(), c.z());
      text += line;
    }
    text += "endloop\nendfacet\n";
  }
  return text + "endsolid grid\n";
}

// Big enough for several of the reader's chunks (and threads), with a partial last chunk.
constexpr int many_triangles = 45'007;

TEST(Stl, BinaryFileReadInChunksKeepsEveryCornerAndSharesThemWithinBlocks) {
  TemporaryFolder folder;
  // A height field (corners shared by up to six triangles, rows of 320) over three blocks,
  // then a soup (no corner shared) that ends in a partial block.
  Mesh mesh = make_height_field(160, 3);
  const Mesh soup = make_random_soup(many_triangles, 7);
  for (const auto& triangle : soup.triangles) {
    const auto base = static_cast<std::int32_t>(mesh.vertices.size());
    for (int c = 0; c < 3; ++c) mesh.vertices.push_back(soup.vertices[triangle[c]]);
    mesh.triangles.push_back({base, base + 1, base + 2});
  }
  save_stl(mesh, folder.path() / "mixed.stl");
  const Mesh loaded = load_stl(folder.path() / "mixed.stl");
  const std::string bytes = file_bytes(folder.path() / "mixed.stl");

  std::vector<std::array<Vector3d, 3>> records(mesh.triangles.size());
  for (std::size_t k = 0; k < records.size(); ++k)
    for (int c = 0; c < 3; ++c) records[k][c] = record_corner(bytes, k, c);
  ASSERT_EQ(loaded.triangles.size(), records.size());
  for (std::size_t k = 0; k < records.size(); ++k)
    for (int c = 0; c < 3; ++c) ASSERT_EQ(corner(loaded, k, c), records[k][c]) << "triangle " << k;
  const Mesh expected = expected_block_vertices(records);
  EXPECT_EQ(loaded.vertices, expected.vertices);
  EXPECT_EQ(loaded.triangles, expected.triangles);
  EXPECT_LT(loaded.vertices.size(), 3 * soup.triangles.size() + (mesh.triangles.size() - soup.triangles.size()));

  const Mesh parsed = parse_stl(bytes, "mixed.stl");
  EXPECT_EQ(parsed.vertices, loaded.vertices);
  EXPECT_EQ(parsed.triangles, loaded.triangles);
  const Mesh ascii = parse_stl(ascii_stl(records), "mixed.stl");
  EXPECT_EQ(ascii.vertices, expected.vertices);
  EXPECT_EQ(ascii.triangles, expected.triangles);
}

TEST(Stl, CornersShareAVertexOnlyWhenTheirBitsAreEqual) {
  // 0 and -0 are equal numbers but not the same bits: they stay two vertices, as the file has them.
  const std::vector<std::array<Vector3d, 3>> corners = {
      {Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0)},
      {Vector3d(-0.0, 0, 0), Vector3d(0, 1, 0), Vector3d(1, 0, 0)},
  };
  const Mesh mesh = parse_stl(ascii_stl(corners), "x.stl");
  ASSERT_EQ(mesh.vertices.size(), 4u);
  EXPECT_EQ(mesh.triangles[1], (std::array<std::int32_t, 3>{3, 2, 1}));
  EXPECT_TRUE(std::signbit(corner(mesh, 1, 0).x()));
}

TEST(Stl, FirstBadTriangleIsNamedWhicheverChunkFindsIt) {
  TemporaryFolder folder;
  save_stl(make_random_soup(many_triangles, 8), folder.path() / "soup.stl");
  std::string bytes = file_bytes(folder.path() / "soup.stl");
  const auto spoil = [&](std::size_t triangle, int coordinate, float value) {
    std::memcpy(bytes.data() + 84 + 50 * triangle + 12 + 4 * coordinate, &value, sizeof value);
  };
  spoil(44'000, 8, std::numeric_limits<float>::quiet_NaN());  // in the last chunk
  spoil(20'001, 0, std::numeric_limits<float>::infinity());   // in the second chunk
  spoil(30'000, 4, -std::numeric_limits<float>::infinity());
  std::ofstream(folder.path() / "bad.stl", std::ios::binary) << bytes;
  for (const bool from_file : {true, false}) {
    try {
      if (from_file)
        load_stl(folder.path() / "bad.stl");
      else
        parse_stl(bytes, "bad.stl");
      FAIL() << "no error";
    } catch (const InputError& error) {
      EXPECT_EQ(error.field(), "triangle 20001") << error.what();
      EXPECT_NE(error.problem().find("must be finite"), std::string::npos) << error.what();
    }
  }
}

TEST(Stl, BinaryFileWhoseHeaderSaysSolidLoadsAsBinary) {
  TemporaryFolder folder;
  save_stl(make_torus_knot(2, 3, 1, 0.2, 20, 6), folder.path() / "knot.stl");
  std::string bytes = file_bytes(folder.path() / "knot.stl");
  bytes.replace(0, 5, "solid");
  std::ofstream(folder.path() / "solid.stl", std::ios::binary) << bytes;
  EXPECT_EQ(load_stl(folder.path() / "solid.stl").vertices, load_stl(folder.path() / "knot.stl").vertices);
}

TEST(Stl, CourseBunnyLoads) {
  const auto seeds = testing::seed_scenes_folder();
  if (!seeds) GTEST_SKIP() << "../shared/seed-scenes is absent";
  EXPECT_EQ(load_stl(*seeds / "data" / "bunny.stl").triangles.size(), 1000u);
}

TEST(Obj, PolygonsAreTriangulatedInFileOrderWithDoubleCoordinates) {
  TemporaryFolder folder;
  const auto path = folder.write("part.obj",
                                 "# a quad and a triangle\n"
                                 "v 0.1 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 0.3\n"
                                 "f 1 2 3 4\n"
                                 "f -1 -4 -3\n");
  const Mesh mesh = load_mesh(path);
  ASSERT_EQ(mesh.triangles.size(), 3u);
  // tinyobjloader's own number parser is within an ulp of strtod, not always equal to it.
  EXPECT_NEAR((corner(mesh, 0, 0) - Vector3d(0.1, 0, 0)).norm(), 0, 1e-16);
  EXPECT_NEAR((corner(mesh, 2, 0) - Vector3d(0, 0, 0.3)).norm(), 0, 1e-16);  // index -1: the last vertex
  EXPECT_EQ(corner(mesh, 2, 1), Vector3d(1, 0, 0));
}

TEST(Obj, FaceWithMissingVertexIsRefused) {
  TemporaryFolder folder;
  const auto path = folder.write("bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 7\n");
  EXPECT_THROW(load_mesh(path), InputError);
}

}  // namespace
}  // namespace raycast
