#include "raycast/mesh_gen.h"

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <stdexcept>
#include <utility>
#include <vector>

namespace raycast {

namespace {

using Eigen::Vector3d;

// Appends the two triangles of quad (a, b, c, d), counter-clockwise seen from outside.
void add_quad(Mesh& mesh, std::int32_t a, std::int32_t b, std::int32_t c, std::int32_t d) {
  mesh.triangles.push_back({a, b, c});
  mesh.triangles.push_back({a, c, d});
}

}  // namespace

Mesh make_uv_sphere(const Vector3d& center, double radius, int rings, int segments) {
  if (rings < 2 || segments < 3) throw std::invalid_argument("make_uv_sphere: too few rings or segments");
  Mesh mesh;
  const double pi = std::numbers::pi;
  mesh.vertices.push_back(center + Vector3d(0, 0, radius));  // north pole
  for (int ring = 1; ring < rings; ++ring) {
    const double polar = pi * ring / rings;
    for (int segment = 0; segment < segments; ++segment) {
      const double azimuth = 2 * pi * segment / segments;
      mesh.vertices.push_back(center + radius * Vector3d(std::sin(polar) * std::cos(azimuth),
                                                         std::sin(polar) * std::sin(azimuth),
                                                         std::cos(polar)));
    }
  }
  const auto south = static_cast<std::int32_t>(mesh.vertices.size());
  mesh.vertices.push_back(center + Vector3d(0, 0, -radius));

  auto ring_vertex = [&](int ring, int segment) {
    return static_cast<std::int32_t>(1 + (ring - 1) * segments + segment % segments);
  };
  for (int segment = 0; segment < segments; ++segment)
    mesh.triangles.push_back({0, ring_vertex(1, segment), ring_vertex(1, segment + 1)});
  for (int ring = 1; ring + 1 < rings; ++ring)
    for (int segment = 0; segment < segments; ++segment)
      add_quad(mesh, ring_vertex(ring, segment), ring_vertex(ring + 1, segment),
               ring_vertex(ring + 1, segment + 1), ring_vertex(ring, segment + 1));
  for (int segment = 0; segment < segments; ++segment)
    mesh.triangles.push_back({south, ring_vertex(rings - 1, segment + 1), ring_vertex(rings - 1, segment)});
  return mesh;
}

Mesh make_icosphere(const Vector3d& center, double radius, int subdivisions) {
  if (subdivisions < 0 || subdivisions > 10) throw std::invalid_argument("make_icosphere: subdivisions must be in 0..10");
  // The icosahedron: three golden rectangles, faces counter-clockwise seen from outside.
  const double g = (1 + std::sqrt(5.0)) / 2;
  std::vector<Vector3d> unit = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                                {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  for (Vector3d& v : unit) v.normalize();
  std::vector<std::array<std::int32_t, 3>> faces = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},  {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int level = 0; level < subdivisions; ++level) {
    // Each edge's midpoint is made once and shared by the two faces of the edge.
    std::map<std::pair<std::int32_t, std::int32_t>, std::int32_t> midpoints;
    const auto midpoint = [&](std::int32_t i, std::int32_t j) {
      const auto [it, added] = midpoints.try_emplace(std::minmax(i, j), static_cast<std::int32_t>(unit.size()));
      if (added) unit.push_back((unit[i] + unit[j]).normalized());
      return it->second;
    };
    std::vector<std::array<std::int32_t, 3>> finer;
    finer.reserve(4 * faces.size());
    for (const auto& [a, b, c] : faces) {
      const std::int32_t ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      finer.push_back({a, ab, ca});
      finer.push_back({ab, b, bc});
      finer.push_back({ca, bc, c});
      finer.push_back({ab, bc, ca});
    }
    faces = std::move(finer);
  }
  Mesh mesh;
  mesh.vertices.reserve(unit.size());
  for (const Vector3d& v : unit) mesh.vertices.push_back(center + radius * v);
  mesh.triangles = std::move(faces);
  return mesh;
}

Mesh make_torus_knot(int p, int q, double knot_radius, double tube_radius, int along, int around) {
  if (along < 3 || around < 3) throw std::invalid_argument("make_torus_knot: too few samples");
  const double pi = std::numbers::pi;
  // The knot winds p times around the torus axis and q times through its hole.
  auto curve = [&](double s) {
    const double r = knot_radius * (2 + std::cos(q * s)) / 3;
    return Vector3d(r * std::cos(p * s), r * std::sin(p * s), knot_radius * std::sin(q * s) / 3);
  };
  Mesh mesh;
  for (int k = 0; k < along; ++k) {
    const double s = 2 * pi * k / along;
    const Vector3d point = curve(s);
    const double step = 1e-4;
    const Vector3d tangent = (curve(s + step) - curve(s - step)).normalized();
    // Away from the torus' core circle: never parallel to the tangent, and periodic.
    const Vector3d core = knot_radius * 2 / 3 * Vector3d(std::cos(p * s), std::sin(p * s), 0);
    const Vector3d outward = point - core;
    const Vector3d normal = (outward - outward.dot(tangent) * tangent).normalized();
    const Vector3d binormal = tangent.cross(normal);
    for (int m = 0; m < around; ++m) {
      const double angle = 2 * pi * m / around;
      mesh.vertices.push_back(point + tube_radius * (std::cos(angle) * normal + std::sin(angle) * binormal));
    }
  }
  auto vertex = [&](int k, int m) {
    return static_cast<std::int32_t>((k % along) * around + (m % around));
  };
  for (int k = 0; k < along; ++k)
    for (int m = 0; m < around; ++m)
      add_quad(mesh, vertex(k, m), vertex(k + 1, m), vertex(k + 1, m + 1), vertex(k, m + 1));
  return mesh;
}

Mesh make_height_field(int cells, std::uint64_t seed) {
  if (cells < 1) throw std::invalid_argument("make_height_field: needs at least one cell");
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> phase(0, 2 * std::numbers::pi);
  const double phases[4] = {phase(random), phase(random), phase(random), phase(random)};
  Mesh mesh;
  mesh.vertices.reserve(static_cast<std::size_t>(cells + 1) * (cells + 1));
  for (int row = 0; row <= cells; ++row) {
    for (int column = 0; column <= cells; ++column) {
      const double x = -1 + 2.0 * column / cells, y = -1 + 2.0 * row / cells;
      const double z = 0.1 * std::sin(3 * x + phases[0]) * std::cos(4 * y + phases[1]) +
                       0.05 * std::sin(11 * x + 7 * y + phases[2]) +
                       0.02 * std::cos(29 * x - 23 * y + phases[3]);
      mesh.vertices.emplace_back(x, y, z);
    }
  }
  auto vertex = [&](int row, int column) { return static_cast<std::int32_t>(row * (cells + 1) + column); };
  mesh.triangles.reserve(2 * static_cast<std::size_t>(cells) * cells);
  for (int row = 0; row < cells; ++row)
    for (int column = 0; column < cells; ++column)
      add_quad(mesh, vertex(row, column), vertex(row, column + 1), vertex(row + 1, column + 1),
               vertex(row + 1, column));
  return mesh;
}

Mesh make_random_soup(int count, std::uint64_t seed) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> unit(0, 1), offset(-0.06, 0.06);
  Mesh mesh;
  mesh.vertices.reserve(3 * static_cast<std::size_t>(count));
  mesh.triangles.reserve(count);
  for (int k = 0; k < count; ++k) {
    const Vector3d centre(unit(random), unit(random), unit(random));
    const auto first = static_cast<std::int32_t>(mesh.vertices.size());
    for (int corner = 0; corner < 3; ++corner)
      mesh.vertices.push_back(centre + Vector3d(offset(random), offset(random), offset(random)));
    mesh.triangles.push_back({first, first + 1, first + 2});
  }
  return mesh;
}

}  // namespace raycast
