// The exact crossing test and the exhaustive loop over a scene's objects.
//
// Why the parity is exact on a closed mesh, also through shared edges and vertices:
//
// 1. One 2D point per vertex. The ray is sheared to the +z axis as in the watertight
//    test of Woop, Benthin and Wald (JCGT 2013): a vertex v maps to
//    x = (v - o)[kx] - sx (v - o)[kz], y = (v - o)[ky] - sy (v - o)[kz]. This is a
//    function of v alone (the same double operations for every triangle, FMA
//    contraction off), so all triangles around a vertex see it at the same rounded
//    point. The rounded points, lifted to their depths, form a closed polyhedral
//    surface of their own, and the ray is its z axis.
// 2. Exact signs. Triangle (A, B, C) contains the ray's 2D point (0, 0) when its edge
//    functions U = Cx By - Cy Bx, V = Ax Cy - Ay Cx, W = Bx Ay - By Ax share one sign.
//    Each sign is computed exactly for the rounded points (product_difference_sign), so
//    the test is exact geometry on the surface of step 1, not a rounded imitation.
// 3. No ties. The ray's point is perturbed symbolically to (e, e^2) for an
//    infinitesimal e > 0 (simulation of simplicity: Edelsbrunner and Muecke, ACM TOG
//    9(1), 1990). The edge function of edge P -> Q then becomes
//    U + e (Qy - Py) + e^2 (Px - Qx): when U is exactly zero its sign is that of
//    Qy - Py, then of Px - Qx (the sign of a double difference is exact); it is zero
//    only when P and Q are the same 2D point. Swapping P and Q negates all three
//    terms, so the two triangles of a shared edge get exactly opposite signs for it.
//    The test is therefore the exact point-in-triangle test of the point (e, e^2),
//    which lies on no edge and at no vertex of any projected triangle: a crossing
//    through an edge or a vertex is owned by exactly those triangles that a line
//    through (e, e^2), parallel to the ray, crosses (one where the surface passes
//    through, none or two where it folds back), whatever the fan around a vertex
//    looks like, and whatever the orientation of the triangles.
// 4. Parity. That line misses every edge and vertex of the surface of step 1, and a
//    line in such general position meets a closed surface (every edge shared by two
//    triangles) an even number of times; so the half of it beyond the origin
//    (z = t > 0) crosses an odd number of times exactly when the origin is inside.
//    A triangle whose projection has zero area is edge-on to the perturbed line
//    and is never crossed (the perturbed U + V + W is its area, so the three
//    signs cannot agree); one with a repeated 2D corner has a zero edge sign and is
//    skipped too.
// 5. The depth t of a crossing is computed in double, with intersect_triangle's
//    formula. Only its comparison with t_min and t_max (0 for contains) can go wrong,
//    and only for an origin within rounding distance of the surface: there "inside"
//    is a matter of rounding anyway.
//
// Spheres count each root of the quadratic in range, a tangent's double root twice
// (even, as a closed surface must be); planes count their one crossing.

#include "raycast/crossings.h"

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <utility>

#include "raycast/plane.h"
#include "raycast/triangle.h"

namespace raycast {

namespace {

// A type in which the product of two doubles is exact: 113 significand bits >= 2 * 53,
// and an exponent range far beyond twice that of double.
#if defined(__SIZEOF_FLOAT128__)
__extension__ typedef __float128 Wide;
#elif LDBL_MANT_DIG >= 106 && LDBL_MAX_EXP >= 4096
typedef long double Wide;
#else
#error "raycast needs binary128 arithmetic (__float128 or a quad long double) for exact signs"
#endif

int sign_of(double x) { return (x > 0) - (x < 0); }

// A vertex in ray space: its sheared 2D point and its depth along the ray.
struct Sheared {
  double x, y, z;
};

Sheared shear(const CrossingRay& r, const double v[3]) {
  const double rel_x = v[r.kx] - r.origin[r.kx];
  const double rel_y = v[r.ky] - r.origin[r.ky];
  const double rel_z = v[r.kz] - r.origin[r.kz];
  return {rel_x - r.shear_x * rel_z, rel_y - r.shear_y * rel_z, r.shear_z * rel_z};
}

bool is_finite(const Sheared& s) { return std::isfinite(s.x) && std::isfinite(s.y) && std::isfinite(s.z); }

// The sign of the perturbed edge function of edge p -> q at the point (e, e^2):
// Qx Py - Qy Px + e (Qy - Py) + e^2 (Px - Qx), exactly (step 3 above).
int perturbed_edge_sign(const Sheared& p, const Sheared& q) {
  if (const int s = product_difference_sign(q.x, p.y, q.y, p.x); s != 0) return s;
  if (q.y != p.y) return q.y > p.y ? 1 : -1;
  if (p.x != q.x) return p.x > q.x ? 1 : -1;
  return 0;
}

}  // namespace

bool crossing_before(const Crossing& x, const Crossing& y) {
  if (x.t != y.t) return x.t < y.t;
  if (x.object != y.object) return x.object < y.object;
  return x.triangle < y.triangle;
}

int product_difference_sign(double a, double b, double c, double d) {
  // The filter. With p = fl(ab), q = fl(cd), D = fl(p - q) and u = 2^-53:
  // |(p - q) - (ab - cd)| <= u (|ab| + |cd|) <= u / (1 - u) M, M = |p| + |q|, so when the
  // sign of D is wrong, |D| <= u (1 + u) / (1 - u) M < 2^-51 fl(M) (2^-51 = 4u leaves room
  // for rounding M and the bound). Requiring M >= 2^-960 keeps underflow out of it:
  // subnormal products err by at most 2^-1075 each, far below 2^-51 M. An overflow makes
  // M infinite or D NaN, and the comparison fails: the exact path takes over.
  const double p = a * b, q = c * d;
  const double difference = p - q;
  const double magnitude = std::abs(p) + std::abs(q);
  if (std::abs(difference) > 0x1p-51 * magnitude && magnitude >= 0x1p-960) return sign_of(difference);
  // Exact: both products are exact in Wide, and a rounded difference keeps its sign.
  const Wide exact = static_cast<Wide>(a) * static_cast<Wide>(b) - static_cast<Wide>(c) * static_cast<Wide>(d);
  return (exact > 0) - (exact < 0);
}

CrossingRay make_crossing_ray(const Ray& ray) {
  // intersect_triangle's axis choice: z is the direction's largest axis, and x, y are
  // swapped when it points down z, which keeps the winding (irrelevant to the count,
  // but the same t bits as the first-hit test where the two agree).
  const Eigen::Vector3d& d = ray.direction;
  CrossingRay r;
  r.origin = ray.origin;
  int kz = 0;
  if (std::abs(d[1]) > std::abs(d[kz])) kz = 1;
  if (std::abs(d[2]) > std::abs(d[kz])) kz = 2;
  int kx = kz == 2 ? 0 : kz + 1;
  int ky = kx == 2 ? 0 : kx + 1;
  if (d[kz] < 0) std::swap(kx, ky);
  r.kx = kx, r.ky = ky, r.kz = kz;
  r.zero_direction = !(d[kz] != 0);  // also true for a NaN direction
  r.shear_x = d[kx] / d[kz];
  r.shear_y = d[ky] / d[kz];
  r.shear_z = 1.0 / d[kz];
  return r;
}

std::optional<double> cross_triangle(const CrossingRay& r, const double a[3], const double b[3], const double c[3]) {
  if (r.zero_direction) return std::nullopt;
  const Sheared sa = shear(r, a), sb = shear(r, b), sc = shear(r, c);
  if (!is_finite(sa) || !is_finite(sb) || !is_finite(sc)) return std::nullopt;

  // The perturbed signs of U (edge b -> c), V (c -> a) and W (a -> b): crossed when
  // they agree, in either orientation.
  const int su = perturbed_edge_sign(sb, sc);
  if (su == 0) return std::nullopt;
  if (perturbed_edge_sign(sc, sa) != su || perturbed_edge_sign(sa, sb) != su) return std::nullopt;

  // The depth, by intersect_triangle's formula on the double edge functions of the
  // corners in canonical_corner_order (as intersect_triangle reads them: the same t
  // bits, whatever the listed order). Reordering negates all three edge functions
  // when the permutation is odd. A value whose double sign disagrees with the exact
  // one is rounding noise and weighs nothing, so t stays a convex combination of the
  // corners' depths.
  const Sheared listed[3] = {sa, sb, sc};
  const std::array<int, 3> order = canonical_corner_order(Eigen::Vector3d(a[0], a[1], a[2]),
                                                          Eigen::Vector3d(b[0], b[1], b[2]),
                                                          Eigen::Vector3d(c[0], c[1], c[2]));
  const bool even = order[1] == (order[0] + 1) % 3;
  const int s = even ? su : -su;
  const Sheared& ca = listed[order[0]];
  const Sheared& cb = listed[order[1]];
  const Sheared& cc = listed[order[2]];
  const double u = cc.x * cb.y - cc.y * cb.x;
  const double v = ca.x * cc.y - ca.y * cc.x;
  const double w = cb.x * ca.y - cb.y * ca.x;
  const double wu = sign_of(u) == s ? u : 0;
  const double wv = sign_of(v) == s ? v : 0;
  const double ww = sign_of(w) == s ? w : 0;
  const double determinant = wu + wv + ww;
  // All three noise: the triangle is seen edge-on, a sliver within rounding of the
  // ray's line, and any of its depths is as good as another.
  if (determinant == 0) return ca.z;
  return (wu * ca.z + wv * cb.z + ww * cc.z) / determinant;
}

int cross_sphere(const Sphere& sphere, const Ray& ray, double t_min, double t_max, double t[2]) {
  // intersect_sphere's quadratic and roots, expression for expression.
  const Eigen::Vector3d& d = ray.direction;
  const Eigen::Vector3d to_eye = ray.origin - sphere.center;
  const double a = d.dot(d);
  if (a == 0) return 0;
  const double b = 2 * d.dot(to_eye);
  const double c = to_eye.dot(to_eye) - sphere.radius * sphere.radius;
  const Eigen::Vector3d perpendicular = to_eye - (b / (2 * a)) * d;
  const double discriminant = 4 * a * (sphere.radius * sphere.radius - perpendicular.dot(perpendicular));
  if (!(discriminant >= 0)) return 0;
  double roots[2];
  if (discriminant == 0) {
    roots[0] = roots[1] = -b / (2 * a);  // tangent: a double root
  } else {
    const double q = -0.5 * (b + std::copysign(std::sqrt(discriminant), b));
    roots[0] = q / a;
    roots[1] = c / q;
    if (roots[0] > roots[1]) std::swap(roots[0], roots[1]);
  }
  int n = 0;
  for (const double root : roots)
    if (root >= t_min && root <= t_max) t[n++] = root;
  return n;
}

namespace {

// Calls emit(t, object, triangle) for every crossing of the scene within [t_min, t_max],
// object by object (unsorted).
template <typename Emit>
void for_each_crossing(const Scene& scene, const Ray& ray, double t_min, double t_max, const Emit& emit) {
  const CrossingRay crossing_ray = make_crossing_ray(ray);
  const auto in_range = [&](double t) { return t >= t_min && t <= t_max; };
  for (std::size_t k = 0; k < scene.objects.size(); ++k) {
    const int object = static_cast<int>(k);
    const Object& shape = scene.objects[k];
    if (const auto* sphere = std::get_if<Sphere>(&shape)) {
      double t[2];
      const int n = cross_sphere(*sphere, ray, t_min, t_max, t);
      for (int r = 0; r < n; ++r) emit(t[r], object, -1);
    } else if (const auto* plane = std::get_if<Plane>(&shape)) {
      if (const auto t = intersect_plane(*plane, ray, t_min); t && *t <= t_max) emit(*t, object, -1);
    } else if (const auto* triangle = std::get_if<Triangle>(&shape)) {
      const auto& corner = triangle->corners;
      if (const auto t = cross_triangle(crossing_ray, corner[0].data(), corner[1].data(), corner[2].data());
          t && in_range(*t))
        emit(*t, object, -1);
    } else {
      const Mesh& mesh = std::get<Mesh>(shape);
      for (std::size_t m = 0; m < mesh.triangles.size(); ++m) {
        const auto& corner = mesh.triangles[m];
        const auto t = cross_triangle(crossing_ray, mesh.vertices[corner[0]].data(), mesh.vertices[corner[1]].data(),
                                      mesh.vertices[corner[2]].data());
        if (t && in_range(*t)) emit(*t, object, static_cast<int>(m));
      }
    }
  }
}

}  // namespace

std::int32_t count_crossings(const Scene& scene, const Ray& ray, double t_min, double t_max) {
  std::int32_t count = 0;
  for_each_crossing(scene, ray, t_min, t_max, [&](double, int, int) { ++count; });
  return count;
}

std::vector<Crossing> list_crossings(const Scene& scene, const Ray& ray, double t_min, double t_max) {
  std::vector<Crossing> crossings;
  for_each_crossing(scene, ray, t_min, t_max,
                    [&](double t, int object, int triangle) { crossings.push_back({t, object, triangle}); });
  std::sort(crossings.begin(), crossings.end(), crossing_before);
  return crossings;
}

}  // namespace raycast
