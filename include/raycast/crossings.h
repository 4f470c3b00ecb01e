#pragma once
// Every surface a ray crosses, counted exactly: the test behind count_intersections,
// list_intersections and contains. On a closed mesh the parity of the count is
// exact, also for rays through shared edges and vertices: each such crossing
// belongs to exactly one of the triangles around it (src/queries/crossings.cpp has the
// argument). The first-hit tests are inclusive instead (a ray through an edge hits
// both triangles), which is right for "what does the ray see" but not for counting.

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "raycast/bvh.h"
#include "raycast/ray.h"
#include "raycast/scene.h"
#include "raycast/sphere.h"

namespace raycast {

// One crossing of a ray with a surface.
struct Crossing {
  double t;      // ray parameter of the crossing
  int object;    // index into Scene::objects
  int triangle;  // triangle index within a mesh; -1 for any other object
};

// The order of list_crossings: by t, then object, then triangle.
bool crossing_before(const Crossing& x, const Crossing& y);

// The sign (-1, 0, 1) of a * b - c * d, exactly, for finite doubles: a double
// filter with a proven error bound, else binary128 arithmetic, in which both
// products are exact.
int product_difference_sign(double a, double b, double c, double d);

// The per-ray constants of the crossing test: the shear of Woop, Benthin and Wald
// (JCGT 2013) that maps the ray to the +z axis, with intersect_triangle's axis choice.
struct CrossingRay {
  Eigen::Vector3d origin;
  int kx, ky, kz;
  double shear_x, shear_y, shear_z;
  bool zero_direction;  // the direction is zero: nothing is crossed
};

// The crossing-test constants of a ray.
CrossingRay make_crossing_ray(const Ray& ray);

// The t at which the ray crosses triangle (a, b, c), if it does (any t: the caller
// checks the range). The test is exact in 2D, with ties broken by simulation of
// simplicity; a triangle whose sheared projection has zero area is never crossed,
// nor one with a non-finite sheared corner. Corner order does not matter.
std::optional<double> cross_triangle(const CrossingRay& ray, const double a[3], const double b[3],
                                     const double c[3]);

// The crossings of a sphere within [t_min, t_max]: both roots of intersect_sphere's
// quadratic (same formulas, same bits), each when in range. A tangent ray (zero
// discriminant) has a double root, counted twice, so that parity stays even.
// Returns how many were written to t (at most 2), nearest first.
int cross_sphere(const Sphere& sphere, const Ray& ray, double t_min, double t_max, double t[2]);

// The number of crossings of the ray with the scene within [t_min, t_max], by the
// exhaustive loop over every object (the reference of the BVH walk).
std::int32_t count_crossings(const Scene& scene, const Ray& ray, double t_min, double t_max);

// The crossings themselves, sorted by crossing_before: exactly those count_crossings counts.
std::vector<Crossing> list_crossings(const Scene& scene, const Ray& ray, double t_min, double t_max);

// count_crossings through the BVH (built from the scene): the same number, faster.
std::int32_t count_crossings(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max);

// count_crossings of one object only, through the BVH (what contains counts).
std::int32_t count_object_crossings(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, int object);

// count_crossings (only_object < 0) or count_object_crossings (of only_object) for
// many rays, into counts[k] for rays[k] within [t_min[k], t_max[k]]: the same numbers,
// faster on trees too big for the caches (the rays' walks interleaved).
void count_crossings(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> t_min,
                     std::span<const double> t_max, int only_object, std::int32_t* counts);

// list_crossings through the BVH: appends the same crossings to out, in the same order.
void list_crossings(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max, std::vector<Crossing>& out);

}  // namespace raycast
