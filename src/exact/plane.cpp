#include "raycast/plane.h"

namespace raycast {

std::optional<double> intersect_plane(const Plane& plane, const Ray& ray, double min_t) {
  const double denominator = ray.direction.dot(plane.normal);
  if (denominator == 0) return std::nullopt;  // parallel: never a NaN or an infinity
  const double t = (plane.point - ray.origin).dot(plane.normal) / denominator;
  // An eye in the plane gives t = 0, culled by any positive min_t.
  if (t >= min_t) return t;
  return std::nullopt;
}

}  // namespace raycast
