// Mesh loading: STL binary and ASCII, OBJ, PLY.

#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>

#include <gtest/gtest.h>

#include "raycast/error.h"
#include "raycast/mesh_gen.h"
#include "raycast/mesh_io.h"
#include "test_support.h"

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

// Big enough for several of the reader's chunks (and threads), with a partial last chunk.
constexpr int many_triangles = 45'007;

TEST(Stl, BinaryFileReadInChunksKeepsEveryCornerAndIndex) {
  TemporaryFolder folder;
  save_stl(make_random_soup(many_triangles, 7), folder.path() / "soup.stl");
  const Mesh loaded = load_stl(folder.path() / "soup.stl");
  const std::string bytes = file_bytes(folder.path() / "soup.stl");
  ASSERT_EQ(loaded.triangles.size(), static_cast<std::size_t>(many_triangles));
  ASSERT_EQ(loaded.vertices.size(), 3u * many_triangles);
  for (std::size_t k = 0; k < loaded.triangles.size(); ++k)
    for (int c = 0; c < 3; ++c) {
      ASSERT_EQ(loaded.triangles[k][c], static_cast<std::int32_t>(3 * k + c));  // every corner its own vertex
      ASSERT_EQ(loaded.vertices[3 * k + c], record_corner(bytes, k, c)) << "triangle " << k;
    }
  const Mesh parsed = parse_stl(bytes, "soup.stl");
  EXPECT_EQ(parsed.vertices, loaded.vertices);
  EXPECT_EQ(parsed.triangles, loaded.triangles);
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
