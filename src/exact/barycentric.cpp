#include "raycast/barycentric.h"

#include <cmath>
#include <utility>

namespace raycast {

Eigen::Vector2d triangle_barycentrics(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                      const Eigen::Vector3d& c, const Ray& ray) {
  const Eigen::Vector3d& d = ray.direction;

  // The shear of the watertight test: the direction's largest axis becomes z.
  int kz = 0;
  if (std::abs(d[1]) > std::abs(d[kz])) kz = 1;
  if (std::abs(d[2]) > std::abs(d[kz])) kz = 2;
  if (d[kz] == 0) return {0, 0};
  int kx = kz == 2 ? 0 : kz + 1;
  int ky = kx == 2 ? 0 : kx + 1;
  if (d[kz] < 0) std::swap(kx, ky);
  const double shear_x = d[kx] / d[kz];
  const double shear_y = d[ky] / d[kz];

  // Sheared corners relative to the origin, then the three edge functions.
  const auto sheared = [&](const Eigen::Vector3d& corner) {
    const Eigen::Vector3d rel = corner - ray.origin;
    return Eigen::Vector2d(rel[kx] - shear_x * rel[kz], rel[ky] - shear_y * rel[kz]);
  };
  const Eigen::Vector2d pa = sheared(a), pb = sheared(b), pc = sheared(c);
  const double edge_a = pc.x() * pb.y() - pc.y() * pb.x();  // weighs corner a
  const double edge_b = pa.x() * pc.y() - pa.y() * pc.x();  // weighs corner b
  const double edge_c = pb.x() * pa.y() - pb.y() * pa.x();  // weighs corner c
  const double determinant = edge_a + edge_b + edge_c;
  if (determinant == 0) return {0, 0};
  return {edge_b / determinant, edge_c / determinant};
}

}  // namespace raycast
