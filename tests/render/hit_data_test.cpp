// Float data (issue 11): the hit maps against the exact path ray by ray, NPY and OpenEXR
// files read back, the orbit's convention, and mesh facts (bounds, degenerate, closed).

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <numbers>
#include <string>

#include <tinyexr.h>

#include "raycast/bvh.h"
#include "raycast/first_hit.h"
#include "raycast/hit_data_io.h"
#include "raycast/hit_maps.h"
#include "raycast/mesh_gen.h"
#include "raycast/mesh_info.h"
#include "raycast/orbit.h"
#include "support/test_support.h"

namespace raycast {
namespace {

// Spheres, a plane, a triangle and a closed mesh, with pixels that miss.
Scene test_scene() {
  Scene scene;
  scene.camera = make_camera({0.1, 0.3, 4}, {0, -0.05, -1}, {0, 1, 0}, 1.5, 1.6, 0.9);
  scene.objects.push_back(Sphere{{-0.6, 0, 0}, 0.4});
  scene.objects.push_back(make_uv_sphere({0.5, 0.1, -0.2}, 0.45, 12, 16));
  scene.objects.push_back(Triangle{{Eigen::Vector3d(-1, -0.5, 0.3), Eigen::Vector3d(0, -0.4, 0.2), Eigen::Vector3d(-0.5, 0.2, 0.1)}});
  scene.objects.push_back(Plane{{0, -0.6, 0}, {0, 1, 0}});
  return scene;
}

// Checks every array of the maps against first_hit on the same viewing ray.
void expect_maps_equal_exact_path(const Scene& scene, const Camera& camera, const HitMaps& maps) {
  Scene viewed = scene;
  viewed.camera = camera;
  int hits = 0, misses = 0;
  for (int i = 0; i < maps.height; ++i)
    for (int j = 0; j < maps.width; ++j) {
      const std::size_t p = static_cast<std::size_t>(i) * maps.width + j;
      const Ray ray = viewing_ray(camera, i, j, maps.width, maps.height);
      const std::optional<Hit> hit = first_hit(viewed, ray, 1.0);
      if (!hit) {
        ++misses;
        EXPECT_EQ(maps.object[p], -1);
        EXPECT_EQ(maps.primitive[p], -1);
        EXPECT_TRUE(std::isinf(maps.t[p]) && std::isinf(maps.distance[p]));
        EXPECT_TRUE(std::isnan(maps.position[3 * p]) && std::isnan(maps.normal_vector[3 * p]));
        continue;
      }
      ++hits;
      ASSERT_EQ(std::bit_cast<std::uint64_t>(maps.t[p]), std::bit_cast<std::uint64_t>(hit->t)) << i << "," << j;
      EXPECT_EQ(maps.object[p], hit->object);
      EXPECT_EQ(maps.primitive[p], hit->triangle < 0 ? 0 : hit->triangle);
      EXPECT_EQ(maps.distance[p], static_cast<float>(hit->t * ray.direction.norm()));
      const Eigen::Vector3d position = ray.origin + hit->t * ray.direction;
      for (int axis = 0; axis < 3; ++axis) {
        EXPECT_EQ(std::bit_cast<std::uint64_t>(maps.position[3 * p + axis]), std::bit_cast<std::uint64_t>(position[axis]));
        EXPECT_EQ(maps.normal_vector[3 * p + axis], static_cast<float>(hit->normal[axis]));
      }
    }
  EXPECT_GT(hits, 100);
  EXPECT_GT(misses, 10);
}

TEST(HitMaps, FastAndExactPathsGiveTheExactHitsOfEveryPixel) {
  const Scene scene = test_scene();
  const SceneBvh bvh = build_scene_bvh(scene);
  // 37 x 23: blocks cut by the right and bottom edges too.
  expect_maps_equal_exact_path(scene, scene.camera, cast_hit_maps(scene, bvh, scene.camera, 37, 23));
  expect_maps_equal_exact_path(scene, scene.camera, cast_hit_maps(scene, scene.camera, 37, 23));
  // Another camera than the scene's, for the same BVH.
  const Camera other = make_camera({2, 1, 3}, {-2, -1, -3}, {0, 1, 0}, 1, 1, 1);
  expect_maps_equal_exact_path(scene, other, cast_hit_maps(scene, bvh, other, 20, 20));
}

TEST(HitMaps, OnlyTheAskedPassesAndRowsReported) {
  const Scene scene = test_scene();
  const SceneBvh bvh = build_scene_bvh(scene);
  HitPasses passes{false, false, false, false, false, false};
  ASSERT_TRUE(select_hit_pass(passes, "object"));
  EXPECT_FALSE(select_hit_pass(passes, "colour"));
  std::atomic<int> largest = 0;
  const HitMaps maps = cast_hit_maps(scene, bvh, scene.camera, 16, 10, passes, [&](int rows) {
    int seen = largest.load();
    while (rows > seen && !largest.compare_exchange_weak(seen, rows)) {}
  });
  EXPECT_EQ(maps.object.size(), 160u);
  EXPECT_TRUE(maps.t.empty() && maps.position.empty() && maps.normal_vector.empty());
  EXPECT_EQ(largest.load(), 10);
}

// A minimal NPY 1.0 reader, written from the format's description.
struct Npy {
  std::string descr;
  std::string shape;
  std::vector<unsigned char> data;
};

Npy read_npy(const std::vector<unsigned char>& bytes) {
  Npy npy;
  EXPECT_GE(bytes.size(), 10u);
  EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + 6), "\x93NUMPY");
  EXPECT_EQ(bytes[6], 1);
  const std::size_t header_size = bytes[8] | (bytes[9] << 8);
  EXPECT_EQ((10 + header_size) % 64, 0u);  // data aligned as numpy writes it
  const std::string header(bytes.begin() + 10, bytes.begin() + 10 + header_size);
  EXPECT_EQ(header.back(), '\n');
  auto value_of = [&](const std::string& key, char open, char close) {
    const auto at = header.find(key);
    const auto start = header.find(open, at + key.size());
    return header.substr(start + 1, header.find(close, start + 1) - start - 1);
  };
  npy.descr = value_of("'descr':", '\'', '\'');
  npy.shape = value_of("'shape':", '(', ')');
  EXPECT_NE(header.find("'fortran_order': False"), std::string::npos);
  npy.data.assign(bytes.begin() + 10 + header_size, bytes.end());
  return npy;
}

TEST(HitData, NpyHoldsTheArraysBitForBit) {
  const Scene scene = test_scene();
  const HitMaps maps = cast_hit_maps(scene, build_scene_bvh(scene), scene.camera, 12, 7);
  const struct {
    const char* pass;
    const char* descr;
    const char* shape;
    const void* values;
    std::size_t bytes;
  } expected[] = {
      {"t", "<f8", "7, 12", maps.t.data(), 8 * 84},
      {"distance", "<f4", "7, 12", maps.distance.data(), 4 * 84},
      {"object", "<i4", "7, 12", maps.object.data(), 4 * 84},
      {"primitive", "<i4", "7, 12", maps.primitive.data(), 4 * 84},
      {"position", "<f8", "7, 12, 3", maps.position.data(), 8 * 3 * 84},
      {"normal_vector", "<f4", "7, 12, 3", maps.normal_vector.data(), 4 * 3 * 84},
  };
  for (const auto& pass : expected) {
    const Npy npy = read_npy(encode_npy(maps, pass.pass));
    EXPECT_EQ(npy.descr, pass.descr) << pass.pass;
    EXPECT_EQ(npy.shape, pass.shape) << pass.pass;
    ASSERT_EQ(npy.data.size(), pass.bytes) << pass.pass;
    EXPECT_EQ(std::memcmp(npy.data.data(), pass.values, pass.bytes), 0) << pass.pass;
  }
}

TEST(HitData, ExrReadsBackWithItsChannels) {
  const Scene scene = test_scene();
  const HitMaps maps = cast_hit_maps(scene, build_scene_bvh(scene), scene.camera, 12, 7);
  const std::vector<unsigned char> bytes = encode_exr(maps, HitPasses{});

  EXRVersion version;
  ASSERT_EQ(ParseEXRVersionFromMemory(&version, bytes.data(), bytes.size()), TINYEXR_SUCCESS);
  EXRHeader header;
  InitEXRHeader(&header);
  const char* error = nullptr;
  ASSERT_EQ(ParseEXRHeaderFromMemory(&header, &version, bytes.data(), bytes.size(), &error), TINYEXR_SUCCESS);
  EXRImage image;
  InitEXRImage(&image);
  ASSERT_EQ(LoadEXRImageFromMemory(&image, &header, bytes.data(), bytes.size(), &error), TINYEXR_SUCCESS);
  EXPECT_EQ(image.width, 12);
  EXPECT_EQ(image.height, 7);
  std::vector<std::string> names;
  for (int c = 0; c < header.num_channels; ++c) names.emplace_back(header.channels[c].name);
  const std::vector<std::string> expected_names{"distance", "normal_vector.X", "normal_vector.Y", "normal_vector.Z",
                                                "object", "position.X", "position.Y", "position.Z", "primitive", "t"};
  EXPECT_EQ(names, expected_names);
  auto channel = [&](const std::string& name) {
    const auto at = std::find(names.begin(), names.end(), name) - names.begin();
    return image.images[at];
  };
  int misses = 0;
  for (std::size_t p = 0; p < 84; ++p) {
    float t, distance, position_y, normal_z;
    std::uint32_t object, primitive;
    std::memcpy(&t, channel("t") + 4 * p, 4);
    std::memcpy(&distance, channel("distance") + 4 * p, 4);
    std::memcpy(&position_y, channel("position.Y") + 4 * p, 4);
    std::memcpy(&normal_z, channel("normal_vector.Z") + 4 * p, 4);
    std::memcpy(&object, channel("object") + 4 * p, 4);
    std::memcpy(&primitive, channel("primitive") + 4 * p, 4);
    EXPECT_EQ(std::bit_cast<std::int32_t>(object), maps.object[p]);
    EXPECT_EQ(std::bit_cast<std::int32_t>(primitive), maps.primitive[p]);
    EXPECT_EQ(distance, maps.distance[p]);
    if (maps.object[p] < 0) {
      ++misses;
      EXPECT_EQ(object, 4294967295u);
      continue;
    }
    EXPECT_EQ(t, static_cast<float>(maps.t[p]));
    EXPECT_EQ(position_y, static_cast<float>(maps.position[3 * p + 1]));
    EXPECT_EQ(normal_z, maps.normal_vector[3 * p + 2]);
  }
  EXPECT_GT(misses, 0);
  FreeEXRImage(&image);
  FreeEXRHeader(&header);
}

TEST(HitData, FilesAppearTogetherOrNotAtAll) {
  testing::TemporaryFolder folder;
  const Scene scene = test_scene();
  const HitMaps maps = cast_hit_maps(scene, build_scene_bvh(scene), scene.camera, 8, 8);
  {
    AtomicFileGroup group;
    add_hit_data_files(group, folder.path(), maps, HitPasses{}, HitDataFormat::npy);
    EXPECT_EQ(testing::list_files(folder.path()).size(), 6u);  // the temporaries
    // Destroyed without commit: as if an error came before the end.
  }
  EXPECT_TRUE(testing::list_files(folder.path()).empty());
  AtomicFileGroup group;
  add_hit_data_files(group, folder.path(), maps, HitPasses{}, HitDataFormat::exr);
  group.commit();
  EXPECT_EQ(testing::list_files(folder.path()), std::vector<std::string>{"hits.exr"});
}

TEST(Orbit, TurnsTheCameraAboutTheAxisKeepingHeightAndDistance) {
  const Camera camera = make_camera({0, 2, 5}, {0, -2, -5}, {0, 1, 0}, 1.5, 1.6, 0.9);
  const Eigen::Vector3d centre(0, 0, 0), up(0, 3, 0);
  const std::vector<Camera> views = orbit_cameras(camera, centre, up, 4);
  ASSERT_EQ(views.size(), 4u);
  // View 0 is the camera itself, bit for bit.
  EXPECT_EQ(views[0].eye, camera.eye);
  EXPECT_EQ(views[0].w, camera.w);
  EXPECT_EQ(views[0].v, camera.v);
  // Counter-clockwise seen from +y: +z goes to +x after a quarter turn.
  EXPECT_TRUE(views[1].eye.isApprox(Eigen::Vector3d(5, 2, 0), 1e-12)) << views[1].eye.transpose();
  EXPECT_TRUE(views[2].eye.isApprox(Eigen::Vector3d(0, 2, -5), 1e-12)) << views[2].eye.transpose();
  for (const Camera& view : views) {
    EXPECT_DOUBLE_EQ(view.eye.y(), 2);
    EXPECT_NEAR((view.eye - centre).norm(), std::sqrt(29.0), 1e-12);
    // Still looking at the centre, with the same focal length and image plane.
    EXPECT_NEAR((-view.w).dot((centre - view.eye).normalized()), 1, 1e-12);
    EXPECT_NEAR(view.u.dot(view.v), 0, 1e-12);
    EXPECT_EQ(view.focal_length, camera.focal_length);
    EXPECT_EQ(view.height, camera.height);
  }
  EXPECT_THROW(orbit_cameras(camera, centre, up, 0), std::invalid_argument);
  EXPECT_THROW(orbit_cameras(camera, centre, Eigen::Vector3d::Zero(), 3), std::invalid_argument);
}

TEST(Orbit, DefaultCentreIsOnTheViewAxisNearestTheSceneCentre) {
  Scene scene;
  scene.camera = make_camera({0, 0, 5}, {0, 0, -1}, {0, 1, 0}, 1, 1, 1);
  scene.objects.push_back(Sphere{{1, 0, -1}, 1});
  scene.objects.push_back(Plane{{0, -1, 0}, {0, 1, 0}});  // unbounded: left out
  EXPECT_EQ(default_orbit_centre(scene, scene.camera), Eigen::Vector3d(0, 0, -1));
  // Nothing bounded: the origin; never closer than the focal length.
  scene.objects = {Plane{{0, -1, 0}, {0, 1, 0}}};
  EXPECT_EQ(default_orbit_centre(scene, scene.camera), Eigen::Vector3d(0, 0, 0));
  scene.camera.eye = {0, 0, -3};
  EXPECT_EQ(default_orbit_centre(scene, scene.camera), Eigen::Vector3d(0, 0, -4));
}

// weld_vertices against a plain ordered map: equal points (by value, so 0 and -0 are
// one point) get one vertex, numbered in order of first use, with the coordinates of
// their first use; unused vertices are left out. Random meshes drawn from a few points
// (many equal, some only as -0 against 0, some vertices never used), and a big
// unshared sphere, where the table is large enough for its lookups to reach memory.
TEST(MeshInfo, WeldingMatchesAnOrderedMapOfPoints) {
  const auto welded_by_map = [](const Mesh& mesh) {
    const auto less = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
    };
    std::map<Eigen::Vector3d, std::int32_t, decltype(less)> ids(less);
    Mesh welded;
    for (const auto& triangle : mesh.triangles) {
      std::array<std::int32_t, 3> corners{};
      for (int c = 0; c < 3; ++c) {
        const Eigen::Vector3d& point = mesh.vertices[triangle[c]];
        const auto [at, added] = ids.emplace(point, static_cast<std::int32_t>(welded.vertices.size()));
        if (added) welded.vertices.push_back(point);
        corners[c] = at->second;
      }
      welded.triangles.push_back(corners);
    }
    return welded;
  };
  const auto expect_same_bits = [](const Mesh& a, const Mesh& b) {
    ASSERT_EQ(a.triangles, b.triangles);
    ASSERT_EQ(a.vertices.size(), b.vertices.size());
    for (std::size_t v = 0; v < a.vertices.size(); ++v)
      ASSERT_EQ(std::memcmp(a.vertices[v].data(), b.vertices[v].data(), 3 * sizeof(double)), 0) << v;
  };
  std::mt19937_64 random(5);
  for (int trial = 0; trial < 200; ++trial) {
    std::uniform_int_distribution<int> coordinate(-2, 2);
    Mesh mesh;
    const int vertices = 1 + trial % 60;
    for (int v = 0; v < vertices; ++v) {
      Eigen::Vector3d point(coordinate(random), coordinate(random), coordinate(random));
      for (int axis = 0; axis < 3; ++axis)
        if (point[axis] == 0 && random() % 2) point[axis] = -0.0;
      mesh.vertices.push_back(point);
    }
    std::uniform_int_distribution<int> vertex(0, vertices - 1);
    for (int t = 0; t < 1 + trial % 90; ++t) mesh.triangles.push_back({vertex(random), vertex(random), vertex(random)});
    expect_same_bits(weld_vertices(mesh), welded_by_map(mesh));
  }
  const Mesh sphere = make_icosphere({0.5, -0.25, 2}, 1, 6);
  Mesh soup;
  for (const auto& triangle : sphere.triangles) {
    const auto first = static_cast<std::int32_t>(soup.vertices.size());
    for (const std::int32_t corner : triangle) soup.vertices.push_back(sphere.vertices[corner]);
    soup.triangles.push_back({first, first + 1, first + 2});
  }
  expect_same_bits(weld_vertices(soup), welded_by_map(soup));
}

TEST(MeshInfo, ClosedSphereAndWhatBreaksIt) {
  const Mesh sphere = make_uv_sphere({1, 2, 3}, 0.5, 8, 12);
  MeshInfo info = describe_mesh(sphere);
  EXPECT_EQ(info.triangles, sphere.triangles.size());
  EXPECT_EQ(info.degenerate_triangles, 0u);
  EXPECT_TRUE(info.closed);
  ASSERT_TRUE(info.bounds);
  EXPECT_NEAR(info.bounds->lower.z(), 2.5, 1e-12);
  EXPECT_NEAR(info.bounds->upper.z(), 3.5, 1e-12);

  // Corners repeated per triangle (as STL stores them) are matched by coordinates.
  Mesh soup;
  for (const auto& triangle : sphere.triangles) {
    const auto first = static_cast<std::int32_t>(soup.vertices.size());
    for (const std::int32_t corner : triangle) soup.vertices.push_back(sphere.vertices[corner]);
    soup.triangles.push_back({first, first + 1, first + 2});
  }
  info = describe_mesh(soup);
  EXPECT_TRUE(info.closed);
  EXPECT_EQ(info.vertices, 3 * sphere.triangles.size());
  EXPECT_EQ(info.distinct_vertices, sphere.vertices.size());
  EXPECT_EQ(weld_vertices(soup).vertices.size(), sphere.vertices.size());

  Mesh open = sphere;
  open.triangles.pop_back();  // a hole
  EXPECT_FALSE(describe_mesh(open).closed);
  Mesh flipped = sphere;
  std::swap(flipped.triangles[0][0], flipped.triangles[0][1]);  // one triangle turned the wrong way
  EXPECT_FALSE(describe_mesh(flipped).closed);
  Mesh doubled = sphere;
  doubled.triangles.push_back(sphere.triangles[0]);  // an edge used by three triangles
  EXPECT_FALSE(describe_mesh(doubled).closed);
  EXPECT_FALSE(describe_mesh(Mesh{}).closed);

  Mesh degenerate = sphere;
  degenerate.vertices.push_back({0, 0, 0});
  degenerate.vertices.push_back({1, 1, 1});
  degenerate.vertices.push_back({2, 2, 2});  // collinear
  const auto n = static_cast<std::int32_t>(degenerate.vertices.size());
  degenerate.triangles.push_back({n - 3, n - 2, n - 1});
  degenerate.triangles.push_back({n - 3, n - 3, n - 1});  // repeated corner
  info = describe_mesh(degenerate);
  EXPECT_EQ(info.degenerate_triangles, 2u);
  EXPECT_FALSE(info.closed);
}

}  // namespace
}  // namespace raycast
