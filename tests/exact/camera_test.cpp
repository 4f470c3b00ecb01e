// Camera frame and viewing rays (issue 2, section 2).

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "raycast/camera.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

TEST(Camera, FrameMatchesCourseWhenUpIsOrthogonalToLook) {
  const Camera camera = make_camera({0, 0, 5}, {0, 0, -1}, {0, 1, 0}, 3, 16.0 / 9, 1);
  EXPECT_EQ(camera.w, Vector3d(0, 0, 1));
  EXPECT_EQ(camera.v, Vector3d(0, 1, 0));
  EXPECT_EQ(camera.u, Vector3d(1, 0, 0));
}

TEST(Camera, UpIsMadeOrthogonalToLook) {
  const Camera camera = make_camera({0, 0, 0}, {0, -1, -1}, {0, 1, 0}, 1, 1, 1);
  EXPECT_NEAR(camera.v.dot(camera.w), 0, 1e-15);
  EXPECT_NEAR(camera.u.dot(camera.w), 0, 1e-15);
  EXPECT_NEAR(camera.v.norm(), 1, 1e-15);
  EXPECT_GT(camera.v.y(), 0);  // still "up"
  EXPECT_NEAR((camera.u.cross(camera.v) - camera.w).norm(), 0, 1e-15);  // right-handed
}

TEST(Camera, UpParallelToLookIsRefused) {
  EXPECT_THROW(make_camera({0, 0, 0}, {0, 1, 0}, {0, 2, 0}, 1, 1, 1), std::invalid_argument);
  EXPECT_THROW(make_camera({0, 0, 0}, {0, 1, 0}, {0, -1, 0}, 1, 1, 1), std::invalid_argument);
  EXPECT_THROW(make_camera({0, 0, 0}, {0, 0, 0}, {0, 1, 0}, 1, 1, 1), std::invalid_argument);
}

TEST(ViewingRay, ReachesImagePlaneAtTOne) {
  const Camera camera = make_camera({1, 2, 3}, {0, 0, -1}, {0, 1, 0}, 2.5, 4, 2);
  const Ray ray = viewing_ray(camera, 0, 0, 8, 4);
  // Not normalized: the point at t = 1 is on the plane focal_length in front of the eye.
  const Vector3d on_plane = point_at(ray, 1);
  EXPECT_DOUBLE_EQ((on_plane - camera.eye).dot(-camera.w), 2.5);
  EXPECT_GT(ray.direction.norm(), 2.5);
}

TEST(ViewingRay, PassesThroughPixelCentres) {
  const Camera camera = make_camera({0, 0, 0}, {0, 0, -1}, {0, 1, 0}, 1, 4, 2);
  // Top-left pixel of a 4 x 2 image: centre at u = -2 + 0.5, v = 1 - 0.5.
  EXPECT_EQ(viewing_ray(camera, 0, 0, 4, 2).direction, Vector3d(-1.5, 0.5, -1));
  // Bottom-right pixel: u = -2 + 3.5, v = 1 - 1.5.
  EXPECT_EQ(viewing_ray(camera, 1, 3, 4, 2).direction, Vector3d(1.5, -0.5, -1));
  EXPECT_EQ(viewing_ray(camera, 1, 3, 4, 2).origin, Vector3d(0, 0, 0));
}

}  // namespace
}  // namespace raycast
