// First hit over a scene: nearest wins, ties go to the earlier object or triangle.

#include <gtest/gtest.h>

#include "raycast/first_hit.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

const Ray down_z{{0.25, 0.25, 5}, {0, 0, -1}};

Mesh two_triangles_at(double z0, double z1) {
  Mesh mesh;
  mesh.vertices = {{0, 0, z0}, {1, 0, z0}, {0, 1, z0}, {0, 0, z1}, {1, 0, z1}, {0, 1, z1}};
  mesh.triangles = {{0, 1, 2}, {3, 4, 5}};
  return mesh;
}

TEST(FirstHit, EmptySceneIsNoHit) {
  EXPECT_FALSE(first_hit(Scene{}, down_z, 1));
}

TEST(FirstHit, EmptyMeshIsNoHit) {
  Scene scene;
  scene.objects.push_back(Mesh{});
  EXPECT_FALSE(first_hit(scene, down_z, 1));
}

TEST(FirstHit, NearestObjectWinsWhateverItsIndex) {
  Scene scene;
  scene.objects.push_back(Plane{{0, 0, -3}, {0, 0, 1}});
  scene.objects.push_back(Sphere{{0.25, 0.25, 0}, 1});
  const auto hit = first_hit(scene, down_z, 1);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, 1);
  EXPECT_EQ(hit->triangle, -1);
  EXPECT_DOUBLE_EQ(hit->t, 4);
  EXPECT_NEAR((hit->normal - Vector3d(0, 0, 1)).norm(), 0, 1e-15);
}

TEST(FirstHit, ExactTieBetweenObjectsGoesToTheEarlier) {
  // Two planes with the same t but different normals: the normal tells which won.
  Scene scene;
  scene.objects.push_back(Plane{{0, 0, 0}, {0, 0, 1}});
  scene.objects.push_back(Plane{{0, 0, 0}, {0, 0, -1}});
  auto hit = first_hit(scene, down_z, 1);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, 0);
  EXPECT_EQ(hit->normal, Vector3d(0, 0, 1));

  std::swap(scene.objects[0], scene.objects[1]);
  hit = first_hit(scene, down_z, 1);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, 0);
  EXPECT_EQ(hit->normal, Vector3d(0, 0, -1));
}

TEST(FirstHit, ExactTieBetweenTrianglesGoesToTheEarlier) {
  // The same triangle twice with opposite winding: equal t, opposite normals.
  Mesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 2}};
  Scene scene;
  scene.objects.push_back(Sphere{{10, 10, 10}, 1});
  scene.objects.push_back(mesh);
  auto hit = first_hit(scene, down_z, 1);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, 1);
  EXPECT_EQ(hit->triangle, 0);
  EXPECT_EQ(hit->normal, Vector3d(0, 0, -1));

  std::swap(std::get<Mesh>(scene.objects[1]).triangles[0], std::get<Mesh>(scene.objects[1]).triangles[1]);
  hit = first_hit(scene, down_z, 1);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->triangle, 0);
  EXPECT_EQ(hit->normal, Vector3d(0, 0, 1));
}

TEST(FirstHit, NearestTriangleOfAMeshWins) {
  Scene scene;
  scene.objects.push_back(two_triangles_at(-1, 2));
  const auto hit = first_hit(scene, down_z, 1);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->triangle, 1);
  EXPECT_DOUBLE_EQ(hit->t, 3);
}

TEST(FirstHit, MinTCullsWhatLiesBeforeIt) {
  Scene scene;
  scene.objects.push_back(two_triangles_at(-1, 4.5));  // triangle 1 at t = 0.5
  const auto hit = first_hit(scene, down_z, 1);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->triangle, 0);
  EXPECT_DOUBLE_EQ(hit->t, 6);
}

}  // namespace
}  // namespace raycast
