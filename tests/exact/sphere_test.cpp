// Ray-sphere intersection edge cases (issue 2, section 2).

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "raycast/sphere.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

const Sphere unit_sphere{{0, 0, 0}, 1};

TEST(Sphere, HitsNearSideFromOutside) {
  const auto t = intersect_sphere(unit_sphere, Ray{{0, 0, 5}, {0, 0, -1}}, 1);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 4);
  EXPECT_EQ(sphere_normal(unit_sphere, {0, 0, 1}), Vector3d(0, 0, 1));
}

TEST(Sphere, UnnormalizedDirectionScalesT) {
  const auto t = intersect_sphere(unit_sphere, Ray{{0, 0, 5}, {0, 0, -2}}, 1);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 2);
}

TEST(Sphere, TangentRayHitsOnce) {
  // The ray y = 1 grazes the sphere at (0, 1, 0): discriminant exactly 0.
  const auto t = intersect_sphere(unit_sphere, Ray{{0, 1, 5}, {0, 0, -1}}, 1);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 5);
}

TEST(Sphere, MissesWhenDiscriminantNegative) {
  EXPECT_FALSE(intersect_sphere(unit_sphere, Ray{{0, 1.0000001, 5}, {0, 0, -1}}, 1));
}

TEST(Sphere, EyeInsideHitsFarSide) {
  const auto t = intersect_sphere(unit_sphere, Ray{{0, 0, 0.5}, {0, 0, 1}}, 0.1);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 0.5);
  // The normal still points outwards.
  EXPECT_EQ(sphere_normal(unit_sphere, {0, 0, 1}), Vector3d(0, 0, 1));
}

TEST(Sphere, BehindTheEyeIsNotHit) {
  EXPECT_FALSE(intersect_sphere(unit_sphere, Ray{{0, 0, 5}, {0, 0, 1}}, 1));
}

TEST(Sphere, CutByImagePlaneGivesFarRoot) {
  // Near root t = 0.5 lies before the image plane (min_t = 1): the far root t = 2.5 is the hit.
  const auto t = intersect_sphere(Sphere{{0, 0, -1.5}, 1}, Ray{{0, 0, 0}, {0, 0, -1}}, 1);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 2.5);
  // Entirely before the image plane: culled.
  EXPECT_FALSE(intersect_sphere(Sphere{{0, 0, -0.5}, 0.25}, Ray{{0, 0, 0}, {0, 0, -1}}, 1));
}

TEST(Sphere, StableRootsForSmallSphereFarAway) {
  // Textbook (-b - sqrt(disc)) / 2a would cancel badly for the far root; compare with
  // the geometric distance computed independently.
  const Sphere sphere{{0, 0, -1e6}, 1e-3};
  const auto t = intersect_sphere(sphere, Ray{{0, 0, 0}, {0, 0, -1}}, 1);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 1e6 - 1e-3, 1e-9);
}

TEST(Sphere, RandomRaysAgreeWithGeometricConstruction) {
  // Independent computation: distance along the unit direction to the closest point
  // to the centre, then back by the half chord.
  std::mt19937_64 random(17);
  std::uniform_real_distribution<double> coordinate(-3, 3);
  int hits = 0;
  for (int k = 0; k < 2000; ++k) {
    const Sphere sphere{{coordinate(random), coordinate(random), coordinate(random)}, 1.5};
    // Aimed within about two radii of the centre, so that about half the rays hit.
    const Eigen::Vector3d origin{coordinate(random), coordinate(random), 10};
    const Eigen::Vector3d aim = sphere.center + Eigen::Vector3d(coordinate(random), coordinate(random), 0);
    const Ray ray{origin, (aim - origin) / 4};
    const Vector3d unit = ray.direction.normalized();
    const double along = (sphere.center - ray.origin).dot(unit);
    const double miss2 = (ray.origin + along * unit - sphere.center).squaredNorm();
    const auto t = intersect_sphere(sphere, ray, 1);
    if (miss2 > sphere.radius * sphere.radius * (1 + 1e-9)) {
      EXPECT_FALSE(t);
      continue;
    }
    if (miss2 > sphere.radius * sphere.radius * (1 - 1e-9)) continue;  // too close to tangent to judge
    ASSERT_TRUE(t);
    const double expected = (along - std::sqrt(sphere.radius * sphere.radius - miss2)) / ray.direction.norm();
    EXPECT_NEAR(*t, expected, 1e-9 * std::abs(expected));
    ++hits;
  }
  EXPECT_GT(hits, 300);
}

}  // namespace
}  // namespace raycast
