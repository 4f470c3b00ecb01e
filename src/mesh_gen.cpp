#include "raycast/mesh_gen.h"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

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
