#pragma once
// Procedural meshes for the default scene, tests and benchmarks.

#include <cstdint>

#include <Eigen/Core>

#include "raycast/mesh.h"

namespace raycast {

// A closed sphere made of 2 * segments * (rings - 1) triangles (poles as triangle fans),
// with outward winding and shared vertices.
Mesh make_uv_sphere(const Eigen::Vector3d& center, double radius, int rings, int segments);

// A closed sphere made by subdividing an icosahedron: each of the 20 faces is
// split into 4^subdivisions triangles, the new vertices pushed out onto the sphere;
// outward winding and shared vertices. Its faces are those of a convex polyhedron.
Mesh make_icosphere(const Eigen::Vector3d& center, double radius, int subdivisions);

// A closed tube of radius tube_radius around a (p, q) torus knot, with outward
// winding: 2 * along * around triangles.
Mesh make_torus_knot(int p, int q, double knot_radius, double tube_radius, int along,
                     int around);

// A height field z = f(x, y) over [-1, 1]^2 on a (cells + 1)^2 grid: 2 cells^2 triangles.
Mesh make_height_field(int cells, std::uint64_t seed);

// count random, overlapping triangles inside the unit cube (a worst case for BVHs).
Mesh make_random_soup(int count, std::uint64_t seed);

}  // namespace raycast
