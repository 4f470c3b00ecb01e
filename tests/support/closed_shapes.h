#pragma once
// Closed meshes for the parity tests, each with points known to be inside and outside.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "raycast/mesh.h"

namespace raycast::testing {

// A closed mesh and points whose side of it is known by construction.
struct ClosedShape {
  std::string name;
  Mesh mesh;
  std::vector<Eigen::Vector3d> inside, outside;
  // A random point inside, from a uniform u in [0, 1)^3 (for random-ray tests).
  Eigen::Vector3d (*random_inside)(const Eigen::Vector3d& u);
};

// A subdivided icosahedron (convex), rotated off the axes.
ClosedShape icosphere_shape();
// A torus (the (1, 0) torus knot tube): the hole is outside.
ClosedShape torus_shape();
// The default scene's (2, 3) torus knot tube: concave, knotted.
ClosedShape torus_knot_shape();
// A star-shaped sphere with bumps and dents (concave), from an icosphere.
ClosedShape bumpy_sphere_shape();
// Unit cubes on the integer grid (an L-shaped block with a square tunnel): every
// coordinate exact, faces coplanar, so rays along the grid run through vertices,
// along edges and inside face planes.
ClosedShape voxel_shape();

// Every one of them.
std::vector<ClosedShape> closed_shapes();

// The mesh's distinct edges' midpoints and its vertices: the hardest targets.
std::vector<Eigen::Vector3d> vertices_and_edge_midpoints(const Mesh& mesh);

}  // namespace raycast::testing
