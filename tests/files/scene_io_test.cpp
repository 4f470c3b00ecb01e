// Scene loading: the course format, values as written, errors that name file and field.

#include <gtest/gtest.h>

#include "raycast/error.h"
#include "raycast/scene_io.h"
#include "support/test_support.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

const char* const full_scene = R"({
  "camera": {"type": "perspective", "focal_length": 3, "eye": [0,0,5], "up": [0,1,0],
             "look": [0,0,-1], "height": 1, "width": 1.7777777778},
  "objects": [
    {"type": "sphere", "center": [0.5, 0, -1], "radius": 0.5},
    {"type": "plane", "point": [0,-1,0], "normal": [0,2,0]},
    {"type": "triangle", "corners": [[-0.5,0,0],[0.5,0,0],[0,0.8660254038,0]]},
    {"type": "soup", "stl": "meshes/one.stl"},
    {"type": "soup", "mesh": "meshes/two.obj"}
  ]
})";

TEST(SceneFile, ReadsEveryKindOfObject) {
  testing::TemporaryFolder folder;
  folder.write("meshes/one.stl",
               "solid one\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
               "endloop\nendfacet\nendsolid one\n");
  folder.write("meshes/two.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n");
  const Scene scene = load_scene(folder.write("scene.json", full_scene));

  EXPECT_EQ(scene.camera.eye, Vector3d(0, 0, 5));
  EXPECT_EQ(scene.camera.focal_length, 3);
  EXPECT_EQ(scene.camera.width, 1.7777777778);
  ASSERT_EQ(scene.objects.size(), 5u);
  EXPECT_EQ(std::get<Sphere>(scene.objects[0]).radius, 0.5);
  EXPECT_EQ(std::get<Plane>(scene.objects[1]).normal, Vector3d(0, 1, 0));  // normalized
  EXPECT_EQ(std::get<Triangle>(scene.objects[2]).corners[2], Vector3d(0, 0.8660254038, 0));
  EXPECT_EQ(std::get<Mesh>(scene.objects[3]).triangles.size(), 1u);
  EXPECT_EQ(std::get<Mesh>(scene.objects[4]).triangles.size(), 2u);
  EXPECT_EQ(count_triangles(scene), 4u);
}

TEST(SceneFile, EmptyObjectListIsAValidScene) {
  const Scene scene = parse_scene(R"({"camera": {"type": "perspective", "focal_length": 1, "eye": [0,0,0],
      "up": [0,1,0], "look": [0,0,-1], "height": 1, "width": 1}, "objects": []})", "s.json", ".");
  EXPECT_TRUE(scene.objects.empty());
}

TEST(SceneFile, ErrorCarriesFileFieldAndProblem) {
  try {
    parse_scene(R"({"camera": {"type": "perspective", "focal_length": 1, "eye": [0,0,0], "up": [0,1,0],
        "look": [0,0,-1], "height": 1, "width": 1},
        "objects": [{"type": "sphere", "center": [0,0,0], "radius": 1},
                    {"type": "sphere", "center": [0,0,0], "radius": 1},
                    {"type": "sphere", "center": [0,0,0], "radius": -1}]})",
                "scene.json", ".");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "scene.json");
    EXPECT_EQ(error.field(), "objects[2].radius");
    EXPECT_EQ(error.problem(), "must be a positive number, got -1");
    EXPECT_STREQ(error.what(), "scene.json: objects[2].radius: must be a positive number, got -1");
  }
}

TEST(SceneFile, CourseScenesLoad) {
  const auto seeds = testing::seed_scenes_folder();
  if (!seeds) GTEST_SKIP() << "../shared/seed-scenes is absent";
  for (const char* name : {"bunny", "inside-a-sphere", "sphere-and-plane", "sphere-packing", "triangle",
                           "two-spheres-and-plane"})
    EXPECT_NO_THROW(load_scene(*seeds / "data" / (std::string(name) + ".json"))) << name;
}

}  // namespace
}  // namespace raycast
