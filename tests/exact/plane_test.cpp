// Ray-plane intersection edge cases (issue 2, section 2).

#include <gtest/gtest.h>

#include <cmath>

#include "raycast/plane.h"

namespace raycast {
namespace {

TEST(Plane, HitsInFront) {
  const Plane floor{{0, -1, 0}, {0, 1, 0}};
  const auto t = intersect_plane(floor, Ray{{0, 0, 0}, {0, -1, -1}}, 0);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 1);
}

TEST(Plane, ParallelRayIsNoHitNotNaN) {
  const Plane floor{{0, -1, 0}, {0, 1, 0}};
  EXPECT_FALSE(intersect_plane(floor, Ray{{0, 0, 0}, {1, 0, -1}}, -INFINITY));
  // Parallel and inside the plane: still no hit (0 / 0 would be NaN).
  EXPECT_FALSE(intersect_plane(floor, Ray{{0, -1, 0}, {1, 0, -1}}, -INFINITY));
}

TEST(Plane, EyeInPlaneIsNoHit) {
  const Plane floor{{0, -1, 0}, {0, 1, 0}};
  EXPECT_FALSE(intersect_plane(floor, Ray{{3, -1, 2}, {0, -1, -1}}, 1));
}

TEST(Plane, BehindIsNoHit) {
  const Plane wall{{0, 0, 5}, {0, 0, 1}};
  EXPECT_FALSE(intersect_plane(wall, Ray{{0, 0, 0}, {0, 0, -1}}, 1));
}

TEST(Plane, HitFromEitherSide) {
  // The normal is never flipped, and a plane is hit from behind as well.
  const Plane wall{{0, 0, -2}, {0, 0, -1}};
  const auto t = intersect_plane(wall, Ray{{0, 0, 0}, {0, 0, -1}}, 1);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 2);
}

TEST(Plane, BeforeImagePlaneIsCulled) {
  const Plane wall{{0, 0, -0.5}, {0, 0, 1}};
  EXPECT_FALSE(intersect_plane(wall, Ray{{0, 0, 0}, {0, 0, -1}}, 1));
}

}  // namespace
}  // namespace raycast
