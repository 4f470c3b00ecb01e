// Ray-triangle intersection edge cases (issue 2, section 2).

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Dense>

#include "raycast/triangle.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

const Vector3d a{0, 0, 0}, b{1, 0, 0}, c{0, 1, 0};

Ray down_z(double x, double y) { return Ray{{x, y, 5}, {0, 0, -1}}; }

TEST(Triangle, InteriorHit) {
  const auto t = intersect_triangle(a, b, c, down_z(0.25, 0.25), 1);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 5);
}

TEST(Triangle, EdgesAndVerticesAreInside) {
  EXPECT_TRUE(intersect_triangle(a, b, c, down_z(0.5, 0), 1));    // edge ab
  EXPECT_TRUE(intersect_triangle(a, b, c, down_z(0, 0.5), 1));    // edge ac
  EXPECT_TRUE(intersect_triangle(a, b, c, down_z(0.5, 0.5), 1));  // edge bc
  EXPECT_TRUE(intersect_triangle(a, b, c, down_z(0, 0), 1));      // vertex a
  EXPECT_TRUE(intersect_triangle(a, b, c, down_z(1, 0), 1));      // vertex b
  EXPECT_TRUE(intersect_triangle(a, b, c, down_z(0, 1), 1));      // vertex c
}

TEST(Triangle, JustOutsideIsAMiss) {
  EXPECT_FALSE(intersect_triangle(a, b, c, down_z(0.5, -1e-12), 1));
  EXPECT_FALSE(intersect_triangle(a, b, c, down_z(-1e-12, 0.5), 1));
  EXPECT_FALSE(intersect_triangle(a, b, c, down_z(0.5 + 1e-12, 0.5), 1));
}

TEST(Triangle, BackFacingIsHitAndNormalNotFlipped) {
  const Ray from_below{{0.25, 0.25, -5}, {0, 0, 1}};
  const auto t = intersect_triangle(a, b, c, from_below, 1);
  ASSERT_TRUE(t);
  EXPECT_DOUBLE_EQ(*t, 5);
  EXPECT_EQ(triangle_normal(a, b, c), Vector3d(0, 0, 1));
  EXPECT_EQ(triangle_normal(a, c, b), Vector3d(0, 0, -1));
}

TEST(Triangle, ParallelRayIsNoHit) {
  EXPECT_FALSE(intersect_triangle(a, b, c, Ray{{-1, 0.25, 0}, {1, 0, 0}}, -INFINITY));
  EXPECT_FALSE(intersect_triangle(a, b, c, Ray{{-1, 0.25, 1}, {1, 0, 0}}, -INFINITY));
}

TEST(Triangle, DegenerateTrianglesAreNoHit) {
  // Collinear corners, and all three corners on one point.
  EXPECT_FALSE(intersect_triangle(a, b, Vector3d(2, 0, 0), down_z(0.5, 0), -INFINITY));
  EXPECT_FALSE(intersect_triangle(a, a, a, down_z(0, 0), -INFINITY));
  EXPECT_FALSE(intersect_triangle(a, b, b, down_z(0.5, 0), -INFINITY));
}

TEST(Triangle, BehindAndBeforeImagePlaneAreCulled) {
  EXPECT_FALSE(intersect_triangle(a, b, c, Ray{{0.25, 0.25, 5}, {0, 0, 1}}, 1));
  EXPECT_FALSE(intersect_triangle(a, b, c, Ray{{0.25, 0.25, 0.5}, {0, 0, -1}}, 1));
}

// Independent computation: Cramer's rule on e + t d = a + alpha (b - a) + beta (c - a).
struct CramerSolution {
  double t, alpha, beta;
};
CramerSolution solve_with_cramer(const Vector3d& a, const Vector3d& b, const Vector3d& c, const Ray& ray) {
  Eigen::Matrix3d m;
  m << b - a, c - a, -ray.direction;
  const Vector3d x = m.fullPivLu().solve(ray.origin - a);
  return {x[2], x[0], x[1]};
}

TEST(Triangle, RandomRaysAgreeWithCramersRule) {
  std::mt19937_64 random(42);
  std::uniform_real_distribution<double> coordinate(-1, 1);
  int hits = 0, misses = 0;
  for (int k = 0; k < 20000; ++k) {
    const Vector3d p{coordinate(random), coordinate(random), coordinate(random)};
    const Vector3d q{coordinate(random), coordinate(random), coordinate(random)};
    const Vector3d r{coordinate(random), coordinate(random), coordinate(random)};
    // Aimed at a point of the triangle's plane with barycentrics in [-0.3, 1.3], so
    // that about half the rays hit; the length of the direction varies too.
    const double u = 1.6 * (coordinate(random) + 1) / 2 - 0.3, v = 1.6 * (coordinate(random) + 1) / 2 - 0.3;
    const Vector3d origin{3 * coordinate(random), 3 * coordinate(random), 3 * coordinate(random)};
    const Vector3d aim = p + u * (q - p) + v * (r - p);
    const Ray ray{origin, (aim - origin) * (0.5 + coordinate(random) + 1)};
    const CramerSolution expected = solve_with_cramer(p, q, r, ray);
    const double margin = 1e-9;  // skip rays too close to an edge to judge independently
    const double gamma = 1 - expected.alpha - expected.beta;
    if (std::abs(expected.alpha) < margin || std::abs(expected.beta) < margin ||
        std::abs(gamma) < margin || std::abs(expected.t - 0.5) < margin)
      continue;
    const bool inside = expected.alpha > 0 && expected.beta > 0 && gamma > 0 && expected.t >= 0.5;
    const auto t = intersect_triangle(p, q, r, ray, 0.5);
    EXPECT_EQ(t.has_value(), inside) << "ray " << k;
    if (inside && t) {
      EXPECT_NEAR(*t, expected.t, 1e-9 * std::max(1.0, std::abs(expected.t)));
      ++hits;
    } else {
      ++misses;
    }
  }
  EXPECT_GT(hits, 1000);
  EXPECT_GT(misses, 1000);
}

}  // namespace
}  // namespace raycast
