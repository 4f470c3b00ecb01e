#include "raycast/mesh.h"

#include "raycast/triangle.h"

namespace raycast {

std::optional<MeshHit> intersect_mesh(const Mesh& mesh, const Ray& ray, double min_t) {
  std::optional<MeshHit> nearest;
  for (std::size_t k = 0; k < mesh.triangles.size(); ++k) {
    const auto& corner = mesh.triangles[k];
    const auto t = intersect_triangle(mesh.vertices[corner[0]], mesh.vertices[corner[1]],
                                      mesh.vertices[corner[2]], ray, min_t);
    // Strictly nearer only: on equal t the lower triangle index stays.
    if (t && (!nearest || *t < nearest->t)) nearest = MeshHit{*t, static_cast<int>(k)};
  }
  return nearest;
}

Eigen::Vector3d mesh_triangle_normal(const Mesh& mesh, int triangle) {
  const auto& corner = mesh.triangles[triangle];
  return triangle_normal(mesh.vertices[corner[0]], mesh.vertices[corner[1]],
                         mesh.vertices[corner[2]]);
}

}  // namespace raycast
