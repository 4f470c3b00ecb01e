// Watertightness: from inside a closed mesh, no ray may slip between triangles.

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <optional>
#include <set>
#include <vector>

#include <Eigen/Geometry>

#include "raycast/bvh.h"
#include "raycast/first_hit.h"
#include "raycast/mesh_gen.h"
#include "raycast/render.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

Mesh rotated(Mesh mesh, const Eigen::Matrix3d& rotation, const Vector3d& offset) {
  for (Vector3d& vertex : mesh.vertices) vertex = rotation * vertex + offset;
  return mesh;
}

Eigen::Matrix3d rotation_about(const Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

struct Orientation {
  Vector3d axis;
  double angle;
  Vector3d eye;
  Vector3d look;
  Vector3d up;
};

const Orientation orientations[] = {
    {{0, 0, 1}, 0, {0, 0, 0}, {0, 0, -1}, {0, 1, 0}},           // looking at a pole, from the centre
    {{1, 2, 3}, 0.7, {0.2, -0.3, 0.1}, {1, 0.3, -0.2}, {0, 0, 1}},  // generic, off centre
    {{-2, 1, 0.5}, 2.1, {-0.4, 0.1, 0.35}, {-0.3, -1, 0.6}, {1, 0, 0}},
};

// Every pixel of the id image, at several sizes, must show the sphere.
TEST(Watertight, EyeInsideFineSphereHitsEveryPixel) {
  for (const Orientation& orientation : orientations) {
    Scene scene;
    // 2 * 160 * 99 = 31,680 triangles.
    scene.objects.push_back(rotated(make_uv_sphere({0, 0, 0}, 1, 100, 160),
                                    rotation_about(orientation.axis, orientation.angle), {0, 0, 0}));
    scene.camera = make_camera(orientation.eye, orientation.look, orientation.up, 0.3, 0.4, 0.225);  // image plane inside the sphere
    for (const auto& [width, height] : {std::pair{48, 27}, std::pair{61, 37}}) {
      const Images images = render(scene, RenderOptions{width, height, {true, false, false}});
      int black = 0;
      for (std::size_t k = 0; k < images.id.pixels.size(); k += 3)
        if (images.id.pixels[k] == 0) ++black;
      EXPECT_EQ(black, 0) << width << "x" << height << " at angle " << orientation.angle;
    }
  }
}

// Rays aimed exactly at every vertex and at every edge's midpoint: the hardest rays.
TEST(Watertight, RaysThroughVerticesAndEdgesNeverSlipThrough) {
  for (const Orientation& orientation : orientations) {
    const Mesh mesh = rotated(make_uv_sphere({0, 0, 0}, 1, 24, 40),
                              rotation_about(orientation.axis, orientation.angle), {0, 0, 0});
    Scene scene;
    scene.objects.push_back(mesh);
    std::set<std::pair<int, int>> edges;
    for (const auto& corner : mesh.triangles)
      for (int k = 0; k < 3; ++k)
        edges.insert(std::minmax(corner[k], corner[(k + 1) % 3]));

    std::vector<Vector3d> targets(mesh.vertices.begin(), mesh.vertices.end());
    for (const auto& [p, q] : edges) targets.push_back((mesh.vertices[p] + mesh.vertices[q]) / 2);
    int misses = 0;
    std::vector<Ray> rays;
    for (const Vector3d& target : targets) {
      rays.push_back(Ray{orientation.eye, target - orientation.eye});
      if (!first_hit(scene, rays.back(), 0.5)) ++misses;
    }
    EXPECT_EQ(misses, 0) << "of " << targets.size() << " rays at angle " << orientation.angle;

    // The fast path, one ray at a time and in bundles of sixteen from the same eye,
    // gives the same answers: the same triangle and t bits, so no miss either.
    const SceneBvh bvh = build_scene_bvh(scene);
    std::vector<std::optional<Hit>> bundled(rays.size());
    first_hits_bvh(scene, bvh, make_bvh_origin(bvh, orientation.eye), rays, 0.5, bundled);
    int differing = 0;
    for (std::size_t k = 0; k < rays.size(); ++k) {
      const auto expected = first_hit(scene, rays[k], 0.5);
      const auto single = intersect_scene_bvh(bvh, rays[k], 0.5);
      const bool same_single = expected && single && single->triangle == expected->triangle &&
                               std::bit_cast<std::uint64_t>(single->t) == std::bit_cast<std::uint64_t>(expected->t);
      const bool same_bundled = expected && bundled[k] && bundled[k]->triangle == expected->triangle &&
                                std::bit_cast<std::uint64_t>(bundled[k]->t) == std::bit_cast<std::uint64_t>(expected->t);
      if (!same_single || !same_bundled) ++differing;
    }
    EXPECT_EQ(differing, 0) << "of " << rays.size() << " rays at angle " << orientation.angle;
  }
}

}  // namespace
}  // namespace raycast
