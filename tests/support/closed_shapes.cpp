#include "support/closed_shapes.h"

#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <utility>

#include <Eigen/Geometry>

#include "raycast/mesh_gen.h"

namespace raycast::testing {

namespace {

using Eigen::Vector3d;

const Eigen::Matrix3d& tilt() {
  static const Eigen::Matrix3d rotation = Eigen::AngleAxisd(0.7, Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  return rotation;
}

// The (p, q) torus knot's centre line, as make_torus_knot draws it.
Vector3d knot_curve(int p, int q, double radius, double s) {
  const double r = radius * (2 + std::cos(q * s)) / 3;
  return {r * std::cos(p * s), r * std::sin(p * s), radius * std::sin(q * s) / 3};
}

// The bumpy sphere's radius in direction v (unit).
double bump_radius(const Vector3d& v) { return 1 + 0.3 * std::sin(3 * v.x()) * std::sin(4 * v.y() + 1) * std::cos(2 * v.z()); }

// Whether the voxel shape holds the unit cube at (x, y, z).
bool voxel_present(int x, int y, int z) {
  if (x < 0 || y < 0 || z < 0 || x >= 5 || y >= 5 || z >= 3) return false;
  if (x >= 3 && y >= 3) return false;  // the notch
  return !(x == 1 && y == 1);          // the tunnel
}

}  // namespace

ClosedShape icosphere_shape() {
  ClosedShape shape{"icosphere", make_icosphere({0, 0, 0}, 1, 3), {}, {}, nullptr};
  for (Vector3d& v : shape.mesh.vertices) v = tilt() * v + Vector3d(0.1, -0.2, 0.05);
  shape.inside = {{0.1, -0.2, 0.05}, {0.5, 0.1, -0.3}, {-0.4, -0.6, 0.2}};
  shape.outside = {{2.1, 0.3, -0.4}, {-1.5, -1.6, 1.2}, {0.1, -0.2, 1.4}};
  shape.random_inside = [](const Vector3d& u) -> Vector3d {
    // A point of the ball of radius 0.9 (inside the inscribed sphere of the mesh).
    const double z = 2 * u.x() - 1, phi = 2 * std::numbers::pi * u.y(), r = 0.9 * std::cbrt(u.z());
    const double s = std::sqrt(1 - z * z);
    return Vector3d(0.1, -0.2, 0.05) + r * Vector3d(s * std::cos(phi), s * std::sin(phi), z);
  };
  return shape;
}

ClosedShape torus_shape() {
  ClosedShape shape{"torus", make_torus_knot(1, 0, 1, 0.35, 48, 24), {}, {}, nullptr};
  shape.inside = {{1, 0, 0}, {0, -1, 0.1}, {-0.7, 0.7, 0}};
  shape.outside = {{0, 0, 0}, {0, 0, 0.5}, {2, 1, 0}, {0.2, 0.1, -0.1}};
  shape.random_inside = [](const Vector3d& u) -> Vector3d {
    // Within 0.3 of the core circle (the tube has radius 0.35, the facets cut 1% off it).
    const double s = 2 * std::numbers::pi * u.x(), a = 2 * std::numbers::pi * u.y(), r = 0.3 * std::sqrt(u.z());
    const Vector3d radial(std::cos(s), std::sin(s), 0);
    return radial + r * (std::cos(a) * radial + std::sin(a) * Vector3d(0, 0, 1));
  };
  return shape;
}

ClosedShape torus_knot_shape() {
  ClosedShape shape{"torus knot", make_torus_knot(2, 3, 1.0, 0.16, 150, 12), {}, {}, nullptr};
  for (const double s : {0.0, 1.0, 2.5, 4.0, 5.5}) shape.inside.push_back(knot_curve(2, 3, 1, s));
  shape.outside = {{0, 0, 0}, {0, 0, 0.4}, {1.3, 0.2, 0.6}, {-2, 0, 0}};
  shape.random_inside = [](const Vector3d& u) -> Vector3d {
    // Within 0.1 of the centre line (the tube has radius 0.16).
    const double s = 2 * std::numbers::pi * u.x();
    const Vector3d offset = 0.1 * std::cbrt(u.y()) * Vector3d(std::cos(7 * u.z()), std::sin(7 * u.z()), std::cos(11 * u.z())).normalized();
    return knot_curve(2, 3, 1, s) + offset;
  };
  return shape;
}

ClosedShape bumpy_sphere_shape() {
  ClosedShape shape{"bumpy sphere", make_icosphere({0, 0, 0}, 1, 3), {}, {}, nullptr};
  for (Vector3d& v : shape.mesh.vertices) v *= bump_radius(v);
  shape.inside = {{0, 0, 0}, {0.3, -0.2, 0.1}, {-0.1, 0.4, -0.3}};
  shape.outside = {{1.5, 0.2, 0.1}, {0, 0, -1.4}, {0.9, 0.9, 0.9}};
  shape.random_inside = [](const Vector3d& u) -> Vector3d {
    // The ball of radius 0.6 (the surface never comes nearer than 0.69).
    const double z = 2 * u.x() - 1, phi = 2 * std::numbers::pi * u.y(), r = 0.6 * std::cbrt(u.z());
    const double s = std::sqrt(1 - z * z);
    return r * Vector3d(s * std::cos(phi), s * std::sin(phi), z);
  };
  return shape;
}

ClosedShape voxel_shape() {
  ClosedShape shape{"voxels", {}, {}, {}, nullptr};
  std::map<std::array<int, 3>, std::int32_t> index;
  const auto vertex = [&](int x, int y, int z) {
    const auto [it, added] = index.try_emplace({x, y, z}, static_cast<std::int32_t>(shape.mesh.vertices.size()));
    if (added) shape.mesh.vertices.emplace_back(x, y, z);
    return it->second;
  };
  // Each face between a present and an absent cube, as two triangles wound
  // counter-clockwise seen from the absent side.
  for (int x = 0; x < 5; ++x)
    for (int y = 0; y < 5; ++y)
      for (int z = 0; z < 3; ++z) {
        if (!voxel_present(x, y, z)) continue;
        for (int axis = 0; axis < 3; ++axis)
          for (const int side : {0, 1}) {
            std::array<int, 3> n{x, y, z};
            n[axis] += side ? 1 : -1;
            if (voxel_present(n[0], n[1], n[2])) continue;
            const int u = (axis + 1) % 3, v = (axis + 2) % 3;
            std::array<std::array<int, 3>, 4> corners;
            for (int k = 0; k < 4; ++k) {
              std::array<int, 3> c{x, y, z};
              c[axis] += side;
              c[u] += (k == 1 || k == 2);
              c[v] += (k >= 2);
              corners[k] = c;
            }
            std::array<std::int32_t, 4> q;
            for (int k = 0; k < 4; ++k) q[k] = vertex(corners[k][0], corners[k][1], corners[k][2]);
            // (u, v) then the axis is right-handed: counter-clockwise seen from +axis.
            if (side) {
              shape.mesh.triangles.push_back({q[0], q[1], q[2]});
              shape.mesh.triangles.push_back({q[0], q[2], q[3]});
            } else {
              shape.mesh.triangles.push_back({q[0], q[2], q[1]});
              shape.mesh.triangles.push_back({q[0], q[3], q[2]});
            }
          }
      }
  for (int x = 0; x < 5; ++x)
    for (int y = 0; y < 5; ++y)
      for (int z = 0; z < 3; ++z)
        (voxel_present(x, y, z) ? shape.inside : shape.outside).emplace_back(x + 0.5, y + 0.5, z + 0.5);
  // Grid points with every cube around them present: rays from them along the grid
  // run through vertices and along edges.
  shape.inside.emplace_back(1, 3, 1);
  shape.inside.emplace_back(3, 1, 2);
  shape.outside.emplace_back(-1, -1, -1);
  shape.outside.emplace_back(4, 4, 1);  // in the notch, on its grid
  shape.random_inside = [](const Vector3d& u) -> Vector3d {
    // A random point of a random present cube.
    const int cube = static_cast<int>(u.x() * 64) % 64;
    int x = cube % 5, y = (cube / 5) % 5, z = (cube / 25) % 3;
    if (!voxel_present(x, y, z)) x = 0;
    const double fx = u.x() * 64 - std::floor(u.x() * 64);
    return Vector3d(x + fx, y + u.y(), z + u.z());
  };
  return shape;
}

std::vector<ClosedShape> closed_shapes() {
  return {icosphere_shape(), torus_shape(), torus_knot_shape(), bumpy_sphere_shape(), voxel_shape()};
}

std::vector<Vector3d> vertices_and_edge_midpoints(const Mesh& mesh) {
  std::set<std::pair<std::int32_t, std::int32_t>> edges;
  for (const auto& corner : mesh.triangles)
    for (int k = 0; k < 3; ++k) edges.insert(std::minmax(corner[k], corner[(k + 1) % 3]));
  std::vector<Vector3d> targets(mesh.vertices.begin(), mesh.vertices.end());
  for (const auto& [p, q] : edges) targets.push_back((mesh.vertices[p] + mesh.vertices[q]) / 2);
  return targets;
}

}  // namespace raycast::testing
