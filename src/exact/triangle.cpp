#include "raycast/triangle.h"

#include <Eigen/Geometry>
#include <bit>
#include <cmath>
#include <cstdint>
#include <utility>

namespace raycast {

namespace {

// A double's rank in IEEE 754 totalOrder as a signed integer: negative values have
// their magnitude bits flipped, so that integer order is totalOrder.
std::int64_t total_order_key(double x) {
  const auto bits = std::bit_cast<std::int64_t>(x);
  return bits ^ static_cast<std::int64_t>(static_cast<std::uint64_t>(bits >> 63) >> 1);
}

// Whether corner p comes before corner q: (x, y, z) lexicographically, by totalOrder.
bool corner_precedes(const Eigen::Vector3d& p, const Eigen::Vector3d& q) {
  for (int axis = 0; axis < 3; ++axis) {
    const std::int64_t kp = total_order_key(p[axis]), kq = total_order_key(q[axis]);
    if (kp != kq) return kp < kq;
  }
  return false;
}

// Watertight ray-triangle intersection: S. Woop, C. Benthin, I. Wald, "Watertight
// Ray/Triangle Intersection", JCGT 2(1), 2013, on corners p0, p1, p2 given in
// canonical order. The ray is sheared to run along +z; the three edge functions
// U, V, W are then 2D cross products of the sheared corners. An edge shared by two
// triangles gives the same edge function up to sign in both (each edge function is
// fl(x*y - z*w) of the edge's two sheared corners, and fl(x*y - z*w) = -fl(z*w - x*y)
// because the build turns off FMA contraction), so a ray through it is inside at
// least one of them: no cracks. Reading the corners in canonical order rather than
// as listed reverses the winding of some triangles, which negates all three of
// their edge functions together: the inside test (one common sign) is unchanged.
std::optional<double> watertight_test(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                      const Eigen::Vector3d& c, const Ray& ray, double min_t) {
  const Eigen::Vector3d& d = ray.direction;

  // Axis where the direction is largest becomes z; swapping x and y when it points
  // down z keeps the triangle's winding, so the edge-function signs keep their meaning.
  int kz = 0;
  if (std::abs(d[1]) > std::abs(d[kz])) kz = 1;
  if (std::abs(d[2]) > std::abs(d[kz])) kz = 2;
  if (d[kz] == 0) return std::nullopt;
  int kx = kz == 2 ? 0 : kz + 1;
  int ky = kx == 2 ? 0 : kx + 1;
  if (d[kz] < 0) std::swap(kx, ky);

  // Shear constants that map the direction to (0, 0, 1).
  const double shear_x = d[kx] / d[kz];
  const double shear_y = d[ky] / d[kz];
  const double shear_z = 1.0 / d[kz];

  // Corners relative to the ray origin, sheared into ray space.
  const Eigen::Vector3d a_rel = a - ray.origin;
  const Eigen::Vector3d b_rel = b - ray.origin;
  const Eigen::Vector3d c_rel = c - ray.origin;
  const double ax = a_rel[kx] - shear_x * a_rel[kz];
  const double ay = a_rel[ky] - shear_y * a_rel[kz];
  const double bx = b_rel[kx] - shear_x * b_rel[kz];
  const double by = b_rel[ky] - shear_y * b_rel[kz];
  const double cx = c_rel[kx] - shear_x * c_rel[kz];
  const double cy = c_rel[ky] - shear_y * c_rel[kz];

  // Edge functions: U weighs corner a, V corner b, W corner c.
  const double u = cx * by - cy * bx;
  const double v = ax * cy - ay * cx;
  const double w = bx * ay - by * ax;

  // Inside when all three have one sign (zero counts as either: edges are inclusive).
  if ((u < 0 || v < 0 || w < 0) && (u > 0 || v > 0 || w > 0)) return std::nullopt;
  const double determinant = u + v + w;
  if (determinant == 0) return std::nullopt;  // parallel ray or zero-area triangle

  // Scaled hit distance, then t itself.
  const double t_scaled =
      u * (shear_z * a_rel[kz]) + v * (shear_z * b_rel[kz]) + w * (shear_z * c_rel[kz]);
  const double t = t_scaled / determinant;
  if (t >= min_t) return t;
  return std::nullopt;
}

}  // namespace

std::array<int, 3> canonical_corner_order(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                          const Eigen::Vector3d& c) {
  const Eigen::Vector3d* corners[3] = {&a, &b, &c};
  std::array<int, 3> order{0, 1, 2};
  // Three compare-exchanges; equal corners keep their listed order (their bits are the same).
  const auto exchange = [&](int i, int j) {
    if (corner_precedes(*corners[order[j]], *corners[order[i]])) std::swap(order[i], order[j]);
  };
  exchange(0, 1);
  exchange(1, 2);
  exchange(0, 1);
  return order;
}

std::optional<double> intersect_triangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                         const Eigen::Vector3d& c, const Ray& ray,
                                         double min_t) {
  // The same operations on the same operands whatever the listed order: the same t bits.
  const Eigen::Vector3d* corners[3] = {&a, &b, &c};
  const std::array<int, 3> order = canonical_corner_order(a, b, c);
  return watertight_test(*corners[order[0]], *corners[order[1]], *corners[order[2]], ray, min_t);
}

Eigen::Vector3d triangle_cross(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return (b - a).cross(c - a);
}

Eigen::Vector3d triangle_normal(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                const Eigen::Vector3d& c) {
  // stableNormalized: a tiny triangle whose cross product would underflow when squared
  // still gets a unit normal.
  return triangle_cross(a, b, c).stableNormalized();
}

}  // namespace raycast
