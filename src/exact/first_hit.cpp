#include "raycast/first_hit.h"

#include <type_traits>

namespace raycast {

std::optional<PreliminaryHit> intersect_object(const Object& object, int object_index,
                                               const Ray& ray, double min_t) {
  return std::visit(
      [&](const auto& shape) -> std::optional<PreliminaryHit> {
        using Shape = std::decay_t<decltype(shape)>;
        std::optional<double> t;
        if constexpr (std::is_same_v<Shape, Sphere>) {
          t = intersect_sphere(shape, ray, min_t);
        } else if constexpr (std::is_same_v<Shape, Plane>) {
          t = intersect_plane(shape, ray, min_t);
        } else if constexpr (std::is_same_v<Shape, Triangle>) {
          t = intersect_triangle(shape.corners[0], shape.corners[1], shape.corners[2], ray,
                                 min_t);
        } else {
          if (auto hit = intersect_mesh(shape, ray, min_t))
            return PreliminaryHit{hit->t, object_index, hit->triangle};
          return std::nullopt;
        }
        if (t) return PreliminaryHit{*t, object_index, -1};
        return std::nullopt;
      },
      object);
}

Eigen::Vector3d surface_normal(const Scene& scene, const Ray& ray, const PreliminaryHit& hit) {
  return std::visit(
      [&](const auto& shape) -> Eigen::Vector3d {
        using Shape = std::decay_t<decltype(shape)>;
        if constexpr (std::is_same_v<Shape, Sphere>) {
          return sphere_normal(shape, point_at(ray, hit.t));
        } else if constexpr (std::is_same_v<Shape, Plane>) {
          return shape.normal;
        } else if constexpr (std::is_same_v<Shape, Triangle>) {
          return triangle_normal(shape.corners[0], shape.corners[1], shape.corners[2]);
        } else {
          return mesh_triangle_normal(shape, hit.triangle);
        }
      },
      scene.objects[hit.object]);
}

Hit complete_hit(const Scene& scene, const Ray& ray, const PreliminaryHit& hit) {
  return Hit{hit.object, hit.triangle, hit.t, surface_normal(scene, ray, hit)};
}

std::optional<Hit> first_hit(const Scene& scene, const Ray& ray, double min_t) {
  std::optional<PreliminaryHit> nearest;
  for (std::size_t k = 0; k < scene.objects.size(); ++k) {
    auto hit = intersect_object(scene.objects[k], static_cast<int>(k), ray, min_t);
    // Strictly nearer only: on equal t the lower object index stays.
    if (hit && (!nearest || hit->t < nearest->t)) nearest = hit;
  }
  if (!nearest) return std::nullopt;
  return complete_hit(scene, ray, *nearest);
}

}  // namespace raycast
