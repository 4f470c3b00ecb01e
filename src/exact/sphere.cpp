#include "raycast/sphere.h"

#include <cmath>

namespace raycast {

std::optional<double> intersect_sphere(const Sphere& sphere, const Ray& ray, double min_t) {
  // Quadratic a t^2 + b t + c = 0 for |e + t d - center|^2 = r^2.
  const Eigen::Vector3d& d = ray.direction;
  const Eigen::Vector3d to_eye = ray.origin - sphere.center;
  const double a = d.dot(d);
  if (a == 0) return std::nullopt;
  const double b = 2 * d.dot(to_eye);
  const double c = to_eye.dot(to_eye) - sphere.radius * sphere.radius;
  // b^2 - 4ac loses r^2 entirely when the sphere is small and far; the equal form
  // 4a (r^2 - |perpendicular|^2), with the perpendicular from the centre to the ray,
  // does not (pbrt-v4, section 6.8.1).
  const Eigen::Vector3d perpendicular = to_eye - (b / (2 * a)) * d;
  const double discriminant =
      4 * a * (sphere.radius * sphere.radius - perpendicular.dot(perpendicular));
  if (!(discriminant >= 0)) return std::nullopt;

  if (discriminant == 0) {  // tangent: one hit
    const double t = -b / (2 * a);
    if (t >= min_t) return t;
    return std::nullopt;
  }

  // Stable roots (Numerical Recipes 5.6): q never subtracts nearly equal numbers.
  const double q = -0.5 * (b + std::copysign(std::sqrt(discriminant), b));
  double t_near = q / a;
  double t_far = c / q;
  if (t_near > t_far) std::swap(t_near, t_far);
  if (t_near >= min_t) return t_near;
  if (t_far >= min_t) return t_far;  // the eye (or min_t) is inside the sphere
  return std::nullopt;
}

Eigen::Vector3d sphere_normal(const Sphere& sphere, const Eigen::Vector3d& point) {
  return (point - sphere.center) / sphere.radius;
}

}  // namespace raycast
