#include "raycast/triangle.h"

#include <Eigen/Geometry>
#include <cmath>
#include <utility>

namespace raycast {

// Watertight ray-triangle intersection: S. Woop, C. Benthin, I. Wald, "Watertight
// Ray/Triangle Intersection", JCGT 2(1), 2013. The ray is sheared to run along +z;
// the three edge functions U, V, W are then 2D cross products of the sheared corners.
// An edge shared by two triangles gives the same edge function with opposite sign
// in both (fl(x*y - z*w) = -fl(z*w - x*y); the build turns off FMA contraction so
// this holds), so a ray through it is inside at least one of them: no cracks.
std::optional<double> intersect_triangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                         const Eigen::Vector3d& c, const Ray& ray,
                                         double min_t) {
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

Eigen::Vector3d triangle_normal(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                const Eigen::Vector3d& c) {
  // stableNormalized: a tiny triangle whose cross product would underflow when squared
  // still gets a unit normal.
  return (b - a).cross(c - a).stableNormalized();
}

}  // namespace raycast
