#pragma once
// Facts about meshes and scenes: counts, bounds, degenerate triangles, closedness
// (for `raycast info`, and for inside/outside queries, which need a closed mesh).

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "raycast/limits.h"
#include "raycast/mesh.h"
#include "raycast/scene.h"

namespace raycast {

// An axis-aligned box, lower <= upper on every axis.
struct Bounds {
  Eigen::Vector3d lower;
  Eigen::Vector3d upper;
};

// The box of the vertices the mesh's triangles use; nothing for a mesh without triangles.
std::optional<Bounds> mesh_bounds(const Mesh& mesh);

// Is triangle k degenerate: (b - a) x (c - a) exactly zero (repeated or collinear corners)?
bool is_degenerate(const Mesh& mesh, int triangle);

// The mesh with vertices at equal coordinates merged into one (first occurrence order),
// and the vertices no triangle uses dropped; triangles keep their order and corner order.
// STL lists every corner of every triangle anew; welded, its edges can be matched
// (is_closed in ray_queries.h matches by index).
Mesh weld_vertices(const Mesh& mesh);

// What `raycast info` reports about a mesh.
struct MeshInfo {
  std::size_t triangles = 0;
  std::size_t vertices = 0;             // as stored
  std::size_t distinct_vertices = 0;    // distinct coordinates among those the triangles use
  std::optional<Bounds> bounds;         // nothing without triangles
  std::size_t degenerate_triangles = 0;
  bool closed = false;                  // at least one triangle and is_closed (ray_queries.h) once welded:
                                        // none with two corners at one point, every edge shared by exactly
                                        // two triangles of opposite orientation (a -> b, b -> a)
};

// Counts, bounds, degenerate triangles and closedness of a mesh.
MeshInfo describe_mesh(const Mesh& mesh);

// The box of an object, or nothing for a plane (unbounded) or an empty mesh.
std::optional<Bounds> object_bounds(const Object& object);

// The box of every bounded object of the scene (planes left out), or nothing when no object is bounded.
std::optional<Bounds> bounded_objects_bounds(const Scene& scene);

// The mesh file each object of a scene file names (empty paths for objects that are
// not soups), resolved against the scene's folder. Reads only the JSON: call after
// load_scene has accepted the file.
std::vector<std::filesystem::path> scene_mesh_files(const std::filesystem::path& scene_file,
                                                    const LoadLimits& limits = {});

// The format of a mesh file as its reader sees it: "stl (binary)", "stl (ascii)", "obj",
// "ply", "gltf" or "glb".
std::string mesh_file_format(const std::filesystem::path& path);

}  // namespace raycast
