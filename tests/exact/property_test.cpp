// Numerical hostility: random scenes with fixed seeds, at scales from 1e-6 to 1e6, with
// the eye inside, on and outside objects. Every hit must have a finite t >= min_t and a
// finite unit normal, so no NaN or Inf can reach an image.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "raycast/first_hit.h"
#include "raycast/mesh_gen.h"
#include "raycast/render.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

// A random scene of every kind of object, every length multiplied by `scale`.
Scene make_random_scene(std::uint64_t seed, double scale) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> coordinate(-2, 2), size(0.05, 1);
  auto point = [&]() -> Vector3d { return scale * Vector3d(coordinate(random), coordinate(random), coordinate(random)); };
  Scene scene;
  for (int k = 0; k < 4; ++k) scene.objects.push_back(Sphere{point(), scale * size(random)});
  for (int k = 0; k < 2; ++k) scene.objects.push_back(Plane{point(), point().normalized()});
  for (int k = 0; k < 4; ++k) scene.objects.push_back(Triangle{{point(), point(), point()}});
  Mesh knot = make_torus_knot(2, 3, 1, 0.3, 48, 8);
  const Vector3d offset = point();
  for (Vector3d& vertex : knot.vertices) vertex = scale * vertex + offset;
  scene.objects.push_back(std::move(knot));
  return scene;
}

// Eyes inside a sphere, exactly on a sphere, on a plane, at a mesh vertex, and outside.
std::vector<Vector3d> eyes_for(const Scene& scene, double scale) {
  const auto& sphere = std::get<Sphere>(scene.objects[0]);
  const auto& plane = std::get<Plane>(scene.objects[4]);
  const auto& mesh = std::get<Mesh>(scene.objects.back());
  return {sphere.center + 0.3 * sphere.radius * Vector3d(1, 0, 0),
          sphere.center + Vector3d(0, sphere.radius, 0),
          plane.point,
          mesh.vertices[5],
          scale * Vector3d(7, -6, 9)};
}

void expect_valid_hit(const std::optional<Hit>& hit, double min_t, const std::string& where) {
  if (!hit) return;
  ASSERT_TRUE(std::isfinite(hit->t)) << where;
  ASSERT_GE(hit->t, min_t) << where;
  ASSERT_TRUE(hit->normal.allFinite()) << where;
  ASSERT_NEAR(hit->normal.norm(), 1, 1e-9) << where << " object " << hit->object << " triangle " << hit->triangle;
}

TEST(NumericalHostility, HitsAreFiniteBeyondMinTWithUnitNormalsAtEveryScale) {
  for (double scale : {1e-6, 1e-3, 1.0, 1e3, 1e6}) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
      const Scene scene = make_random_scene(seed, scale);
      std::mt19937_64 random(seed * 7919);
      std::normal_distribution<double> gaussian;
      int hits = 0;
      for (const Vector3d& eye : eyes_for(scene, scale)) {
        for (int k = 0; k < 400; ++k) {
          const Vector3d direction = scale * Vector3d(gaussian(random), gaussian(random), gaussian(random));
          for (double min_t : {1e-9, 1.0}) {
            const auto hit = first_hit(scene, Ray{eye, direction}, min_t);
            expect_valid_hit(hit, min_t, "scale " + std::to_string(scale) + " seed " + std::to_string(seed));
            hits += hit.has_value();
          }
        }
      }
      EXPECT_GT(hits, 500) << "scale " << scale << ": too few hits to mean anything";
    }
  }
}

TEST(NumericalHostility, ViewingRaysFromInsideAndOnObjects) {
  for (double scale : {1e-6, 1.0, 1e6}) {
    Scene scene = make_random_scene(11, scale);
    for (const Vector3d& eye : eyes_for(scene, scale)) {
      scene.camera = make_camera(eye, {1, 0.2, -0.3}, {0, 0, 1}, scale * 0.01, scale * 0.016, scale * 0.009);
      for (int i = 0; i < 9; ++i)
        for (int j = 0; j < 16; ++j) {
          const Ray ray = viewing_ray(scene.camera, i, j, 16, 9);
          expect_valid_hit(first_hit(scene, ray, 1), 1, "viewing ray at scale " + std::to_string(scale));
        }
    }
  }
}

}  // namespace
}  // namespace raycast

namespace raycast {
namespace {

// Degenerate meshes must load and render in bounded time, with the exact answer.
Mesh make_repeated(int count, const std::array<Eigen::Vector3d, 3>& corners) {
  Mesh mesh;
  mesh.vertices.assign(corners.begin(), corners.end());
  mesh.triangles.assign(count, {0, 1, 2});
  return mesh;
}

TEST(DegenerateMeshes, RenderInBoundedTimeWithTheExactAnswer) {
  const std::pair<const char*, Mesh> meshes[] = {
      {"identical", make_repeated(100'000, {Eigen::Vector3d(-1, -1, 0), Eigen::Vector3d(1, -1, 0), Eigen::Vector3d(0, 1, 0)})},
      {"one point", make_repeated(100'000, {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 0)})},
      {"collinear", make_repeated(100'000, {Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0)})},
  };
  for (const auto& [name, mesh] : meshes) {
    Scene scene;
    scene.camera = make_camera({0, 0, 3}, {0, 0, -1}, {0, 1, 0}, 1, 1.6, 0.9);
    scene.objects.push_back(mesh);
    const Images images = render(scene, RenderOptions{16, 9, {true, false, true}});
    // Identical triangles: the first one wins every hit; the other two have no area.
    const bool expect_hits = std::string(name) == "identical";
    const std::size_t centre = 4 * 16 + 8;
    EXPECT_EQ(images.id.pixels[3 * centre] != 0, expect_hits) << name;
    const auto hit = first_hit(scene, viewing_ray(scene.camera, 4, 8, 16, 9), 1);
    EXPECT_EQ(hit.has_value(), expect_hits) << name;
    if (hit) {
      EXPECT_EQ(hit->triangle, 0) << name;
    }
  }
}

}  // namespace
}  // namespace raycast
