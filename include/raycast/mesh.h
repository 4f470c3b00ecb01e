#pragma once
// Triangle meshes ("soups") and their first hit (textbook step: triangle soup).

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "raycast/ray.h"

namespace raycast {

// An indexed triangle mesh. Triangle k has corners vertices[triangles[k][0..2]].
struct Mesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<std::int32_t, 3>> triangles;
};

// The nearest hit over a mesh's triangles: t and the triangle index.
struct MeshHit {
  double t;
  int triangle;
};

// The first hit over every triangle of the mesh; on equal t the lower triangle index wins.
std::optional<MeshHit> intersect_mesh(const Mesh& mesh, const Ray& ray, double min_t);

// The unit normal of triangle k of the mesh.
Eigen::Vector3d mesh_triangle_normal(const Mesh& mesh, int triangle);

}  // namespace raycast
