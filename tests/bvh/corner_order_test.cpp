// A triangle's answer does not depend on how its corners are listed (issue 9,
// section 3): the same hit or miss and the same t bits for all six corner orders,
// on the exact path and through the BVH, while the normal follows the listed order;
// so the earliest of several listings of one triangle wins every pixel.

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "bvh/bvh_traverse_kernel.h"
#include "raycast/bvh.h"
#include "raycast/first_hit.h"
#include "raycast/mesh_gen.h"
#include "raycast/render.h"
#include "raycast/triangle.h"
#include "support/test_support.h"

namespace raycast {
namespace {

using Eigen::Vector3d;

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

// The six orders of three corners: the listed one, two rotations, three reversals.
constexpr std::array<std::array<int, 3>, 6> corner_orders{
    {{0, 1, 2}, {1, 2, 0}, {2, 0, 1}, {0, 2, 1}, {2, 1, 0}, {1, 0, 2}}};

// A random point of the triangle: inside (kind % 4 == 0), on an edge (1) or at a
// corner (2, 3): the watertight test's edge cases.
Vector3d aim_point(const std::array<Vector3d, 3>& corner, int kind, std::mt19937_64& random) {
  std::uniform_real_distribution<double> unit(0, 1);
  std::uniform_int_distribution<int> which(0, 2);
  if (kind % 4 == 0) {
    double u = unit(random), v = unit(random);
    if (u + v > 1) u = 1 - u, v = 1 - v;
    return (1 - u - v) * corner[0] + u * corner[1] + v * corner[2];
  }
  const int first = which(random);
  if (kind % 4 == 1) {
    const double s = unit(random);
    return (1 - s) * corner[first] + s * corner[(first + 1) % 3];
  }
  return corner[first];
}

// Random triangles (scales from 2^-10 to 2^10, some slivers) and rays from random
// points around them, aimed at their insides, edges and corners or anywhere.
struct Case {
  std::array<Vector3d, 3> corner;
  Ray ray;
  double min_t;
};

std::vector<Case> random_cases(int count, std::uint64_t seed) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> coordinate(-1, 1);
  std::uniform_int_distribution<int> scale_exponent(-10, 10);
  std::normal_distribution<double> normal;
  std::vector<Case> cases;
  for (int k = 0; k < count; ++k) {
    Case c;
    const double scale = std::ldexp(1.0, scale_exponent(random));
    const Vector3d offset = scale * Vector3d(coordinate(random), coordinate(random), coordinate(random));
    for (Vector3d& p : c.corner) p = offset + scale * Vector3d(coordinate(random), coordinate(random), coordinate(random));
    if (k % 11 == 0) c.corner[2] = c.corner[0] + 1e-9 * (c.corner[1] - c.corner[0]);  // a sliver
    const Vector3d origin = offset + 3 * scale * Vector3d(coordinate(random), coordinate(random), coordinate(random));
    Vector3d direction = k % 4 == 3 ? Vector3d(normal(random), normal(random), normal(random))
                                    : aim_point(c.corner, k, random) - origin;
    if (direction.squaredNorm() == 0) direction = Vector3d(0, 0, 1);
    c.ray = {origin, direction};
    c.min_t = k % 5 == 0 ? 1e-3 : 0.0;
    cases.push_back(c);
  }
  return cases;
}

TEST(CornerOrder, ExactTestGivesTheSameHitAndTBitsForAllSixOrders) {
  const std::vector<Case> cases = random_cases(300000, 91);
  int hits = 0;
  for (std::size_t k = 0; k < cases.size(); ++k) {
    const Case& c = cases[k];
    const auto listed = intersect_triangle(c.corner[0], c.corner[1], c.corner[2], c.ray, c.min_t);
    hits += listed.has_value();
    for (const auto& order : corner_orders) {
      const auto other = intersect_triangle(c.corner[order[0]], c.corner[order[1]], c.corner[order[2]], c.ray, c.min_t);
      ASSERT_EQ(listed.has_value(), other.has_value()) << "case " << k << " order " << order[0] << order[1] << order[2];
      if (listed) {
        ASSERT_EQ(bits(*listed), bits(*other)) << "case " << k << " order " << order[0] << order[1] << order[2];
      }
    }
  }
  EXPECT_GT(hits, 100000);  // most aimed rays hit (edges and corners included)
}

TEST(CornerOrder, CanonicalOrderIsTheSortedCorners) {
  // Lexicographic by (x, y, z); -0 before +0 (totalOrder), which a plain < would call equal.
  const Vector3d p(0, 5, 1), q(0, 5, 2), r(-1, 9, 9), negative_zero(-0.0, 0, 0), zero(0.0, 0, 0);
  EXPECT_EQ(canonical_corner_order(p, q, r), (std::array<int, 3>{2, 0, 1}));
  EXPECT_EQ(canonical_corner_order(q, r, p), (std::array<int, 3>{1, 2, 0}));
  EXPECT_EQ(canonical_corner_order(zero, negative_zero, p), (std::array<int, 3>{1, 0, 2}));
  EXPECT_EQ(canonical_corner_order(negative_zero, zero, p), (std::array<int, 3>{0, 1, 2}));
}

TEST(CornerOrder, NormalStillFollowsTheListedOrder) {
  const Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  EXPECT_EQ(triangle_normal(a, b, c), Vector3d(0, 0, 1));
  EXPECT_EQ(triangle_normal(b, c, a), Vector3d(0, 0, 1));
  EXPECT_EQ(triangle_normal(c, b, a), Vector3d(0, 0, -1));
  EXPECT_EQ(triangle_normal(a, c, b), Vector3d(0, 0, -1));
}

// One mesh of random overlapping triangles, its faces in one of the six orders.
Mesh soup_in_order(const Mesh& soup, const std::array<int, 3>& order) {
  Mesh mesh = soup;
  for (auto& face : mesh.triangles) face = {face[order[0]], face[order[1]], face[order[2]]};
  return mesh;
}

using testing::same_hit;

std::string describe(const std::optional<Hit>& hit) {
  if (!hit) return "miss";
  return std::to_string(hit->object) + "/" + std::to_string(hit->triangle) + " t bits " + std::to_string(bits(hit->t));
}

TEST(CornerOrder, BvhGivesTheSameHitsAndTBitsForAllSixOrders) {
  const Mesh soup = make_random_soup(1000, 17);
  std::mt19937_64 random(5);
  std::uniform_real_distribution<double> coordinate(-0.5, 1.5);
  std::uniform_int_distribution<std::size_t> face(0, soup.triangles.size() - 1);
  // Arbitrary rays (single-ray walk) and bundles of sixteen rays from one eye (the renderer's walk).
  std::vector<Ray> rays;
  for (int k = 0; k < 6000; ++k) {
    const Vector3d origin(coordinate(random), coordinate(random), coordinate(random));
    const auto& f = soup.triangles[face(random)];
    const std::array<Vector3d, 3> corner{soup.vertices[f[0]], soup.vertices[f[1]], soup.vertices[f[2]]};
    rays.push_back({origin, aim_point(corner, k, random) - origin});
  }
  const Vector3d eye(0.5, 0.5, 3);
  std::vector<Ray> eye_rays;
  for (int k = 0; k < 6000; ++k) {
    const auto& f = soup.triangles[face(random)];
    const std::array<Vector3d, 3> corner{soup.vertices[f[0]], soup.vertices[f[1]], soup.vertices[f[2]]};
    eye_rays.push_back({eye, aim_point(corner, k % 3, random) - eye});
  }

  // The exhaustive loop on every stride-th ray (every ray but in the sanitizer suite).
  const std::size_t stride = testing::reference_stride();
  Scene listed_scene;
  listed_scene.objects = {soup};
  std::vector<std::optional<Hit>> listed(rays.size()), listed_eye(eye_rays.size());
  for (std::size_t k = 0; k < rays.size(); k += stride) listed[k] = first_hit(listed_scene, rays[k], 0);
  for (std::size_t k = 0; k < eye_rays.size(); k += stride) listed_eye[k] = first_hit(listed_scene, eye_rays[k], 0);

  std::vector<detail::TraversalKernel> kernels{detail::TraversalKernel::generic};
  if (detail::traversal_kernel_available(detail::TraversalKernel::avx2)) kernels.push_back(detail::TraversalKernel::avx2);
  if (detail::traversal_kernel_available(detail::TraversalKernel::avx512)) kernels.push_back(detail::TraversalKernel::avx512);
  int hits = 0;
  for (const auto& order : corner_orders) {
    Scene scene;
    scene.objects = {soup_in_order(soup, order)};
    const SceneBvh bvh = build_scene_bvh(scene);
    const BvhOrigin origin = make_bvh_origin(bvh, eye);
    std::vector<std::optional<Hit>> exact(rays.size()), exact_eye(eye_rays.size());
    for (std::size_t k = 0; k < rays.size(); k += stride) exact[k] = first_hit(scene, rays[k], 0);
    for (std::size_t k = 0; k < eye_rays.size(); k += stride) exact_eye[k] = first_hit(scene, eye_rays[k], 0);
    for (const auto kernel : kernels) {
      detail::limit_traversal_kernel(kernel);
      detail::set_wide_leaf_policy(detail::WideLeafPolicy::always);  // reach the AVX-512 leaf test
      std::vector<std::optional<Hit>> bundled(eye_rays.size());
      first_hits_bvh(scene, bvh, origin, eye_rays, 0, bundled);
      int failures = 0;
      for (std::size_t k = 0; k < rays.size() && failures < 5; ++k) {
        const auto found = intersect_scene_bvh(bvh, rays[k], 0);
        const std::optional<Hit> fast = found ? std::optional<Hit>(complete_hit(scene, rays[k], *found)) : std::nullopt;
        hits += fast.has_value();
        if (k % stride != 0) continue;
        // The same triangle and t bits as the listed order; the normal of this order's listing.
        const bool same_as_listed =
            exact[k].has_value() == listed[k].has_value() &&
            (!exact[k] || (exact[k]->triangle == listed[k]->triangle && bits(exact[k]->t) == bits(listed[k]->t)));
        if (!same_as_listed || !same_hit(exact[k], fast)) {
          ++failures;
          ADD_FAILURE() << "ray " << k << " order " << order[0] << order[1] << order[2] << ": listed "
                        << describe(listed[k]) << ", exact " << describe(exact[k]) << ", fast " << describe(fast);
        }
      }
      for (std::size_t k = 0; k < eye_rays.size() && failures < 5; k += stride) {
        const auto& hit = exact_eye[k];
        const bool same_as_listed =
            hit.has_value() == listed_eye[k].has_value() &&
            (!hit || (hit->triangle == listed_eye[k]->triangle && bits(hit->t) == bits(listed_eye[k]->t)));
        if (!same_as_listed || !same_hit(hit, bundled[k])) {
          ++failures;
          ADD_FAILURE() << "eye ray " << k << " order " << order[0] << order[1] << order[2] << ": listed "
                        << describe(listed_eye[k]) << ", exact " << describe(hit) << ", bundled "
                        << describe(bundled[k]);
        }
      }
    }
  }
  detail::set_wide_leaf_policy(detail::WideLeafPolicy::adaptive);
  detail::limit_traversal_kernel(detail::TraversalKernel::avx512);
  EXPECT_GT(hits, 6 * 4500);
}

Scene facing_camera(std::vector<Object> objects) {
  Scene scene;
  scene.camera = make_camera({0, 0, 5}, {0, 0, -1}, {0, 1, 0}, 1, 1.6, 0.9);
  scene.objects = std::move(objects);
  return scene;
}

// Renders with both accelerators and checks that the scene with the extra
// listings gives exactly the images of the first listing alone.
void expect_same_images_as_first_alone(const Scene& alone, const Scene& listed_again, const std::string& what) {
  for (const Accelerator accelerator : {Accelerator::bvh, Accelerator::exhaustive}) {
    RenderOptions options;
    // (The exhaustive loop at a quarter of the pixels: it is the slow reference. In the
    // sanitizer suite, with a reference stride of 4, a sixteenth.)
    const int shrink = static_cast<int>(std::sqrt(static_cast<double>(testing::reference_stride())));
    options.width = accelerator == Accelerator::bvh ? 320 : 160 / shrink;
    options.height = accelerator == Accelerator::bvh ? 180 : 90 / shrink;
    options.accelerator = accelerator;
    const Images expected = render(alone, options), actual = render(listed_again, options);
    const std::string name = what + (accelerator == Accelerator::bvh ? " (bvh)" : " (exhaustive)");
    int coloured = 0, later = 0;
    for (std::size_t p = 0; p < expected.id.pixels.size(); p += 3) {
      coloured += expected.id.pixels[p] != 0 || expected.id.pixels[p + 1] != 0 || expected.id.pixels[p + 2] != 0;
      later += expected.id.pixels[p] != actual.id.pixels[p] || expected.id.pixels[p + 1] != actual.id.pixels[p + 1] ||
               expected.id.pixels[p + 2] != actual.id.pixels[p + 2];
    }
    EXPECT_EQ(later, 0) << name << ": pixels not showing object 0";
    EXPECT_GT(coloured, options.width * options.height / 20) << name;  // the test sees something
    EXPECT_EQ(expected.depth.pixels, actual.depth.pixels) << name;
    EXPECT_EQ(expected.normal.pixels, actual.normal.pixels) << name << ": the normal of the first listing";
  }
}

TEST(CornerOrder, TriangleListedThreeTimesRendersAsTheFirstEverywhere) {
  std::mt19937_64 random(3);
  std::uniform_real_distribution<double> jitter(-0.8, 0.8), depth(-1, 1);
  for (int k = 0; k < 8; ++k) {
    // Big triangles across the view, at random depths and slants.
    std::array<Vector3d, 3> corner;
    for (int i = 0; i < 3; ++i) {
      const double angle = 2.0943951023931953 * i + jitter(random);
      corner[i] = Vector3d(2 * std::cos(angle), 2 * std::sin(angle), depth(random));
    }
    const Triangle first{corner}, rotated{{corner[1], corner[2], corner[0]}}, reversed{{corner[2], corner[1], corner[0]}};
    expect_same_images_as_first_alone(facing_camera({first}), facing_camera({first, rotated, reversed}),
                                      "triangle " + std::to_string(k));
  }
}

TEST(CornerOrder, MeshListedTwiceWithRotatedCornersRendersAsTheFirstEverywhere) {
  const Mesh knot = make_torus_knot(2, 3, 1, 0.35, 120, 12);
  Mesh rotated = knot, rotated_twice = knot;
  for (auto& face : rotated.triangles) face = {face[1], face[2], face[0]};
  for (auto& face : rotated_twice.triangles) face = {face[2], face[0], face[1]};
  expect_same_images_as_first_alone(facing_camera({knot}), facing_camera({knot, rotated}), "knot, rotated once");
  expect_same_images_as_first_alone(facing_camera({knot}), facing_camera({knot, rotated_twice}), "knot, rotated twice");
}

}  // namespace
}  // namespace raycast
