#pragma once
// The batch ray queries beside cast_rays: any hit (occluded), every crossing
// (count_intersections, list_intersections) and point containment (contains), over
// rays read in place from the caller's arrays, in parallel (oneTBB), with results
// identical for any thread count.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "raycast/bvh.h"
#include "raycast/mesh.h"
#include "raycast/ray.h"
#include "raycast/ray_batch.h"
#include "raycast/scene.h"

namespace raycast {

// Whether the ray hits anything with t_min <= t <= t_max, by first_hit's own
// inclusive tests: exactly whether first_hit(scene, ray, t_min) exists and has
// t <= t_max (bvh built from scene). Stops at the first hit it finds.
bool occluded(const SceneBvh& bvh, const Ray& ray, double t_min, double t_max);

// occluded for rays[k] within [t_min[k], t_max[k]] into out[k] (1 or 0): the same
// answers, faster on trees too big for the caches (the rays' walks interleaved).
void occluded(const SceneBvh& bvh, std::span<const Ray> rays, std::span<const double> t_min,
              std::span<const double> t_max, std::uint8_t* out);

// occluded for every ray of the batch: out[k] = 1 or 0. Throws Cancelled when
// cancel is set (checked between chunks of batch_grain rays).
void occluded(const SceneBvh& bvh, const RayBatch& rays, std::uint8_t* out, const CancelFlag* cancel = nullptr);

// count_crossings (raycast/crossings.h) for every ray of the batch: every surface
// crossed within [t_min, t_max], with exact parity on closed meshes.
void count_intersections(const SceneBvh& bvh, const RayBatch& rays, std::int32_t* out,
                         const CancelFlag* cancel = nullptr);

// Every crossing of every ray, in CSR form: ray k's crossings are entries
// offsets[k] .. offsets[k + 1] - 1, sorted by (t, object, primitive).
struct IntersectionList {
  std::vector<std::int64_t> offsets;    // rays + 1 entries, offsets[0] = 0
  std::vector<double> t;                // ray parameter of each crossing
  std::vector<std::int32_t> object;     // index into Scene::objects
  std::vector<std::int32_t> primitive;  // triangle index within a mesh, -1 for other objects
};

// list_crossings for every ray of the batch: exactly the crossings count_intersections counts.
IntersectionList list_intersections(const SceneBvh& bvh, const RayBatch& rays, const CancelFlag* cancel = nullptr);

// The fixed direction of the rays that contains casts (generic: along no axis or diagonal).
inline constexpr double contains_direction[3] = {0.4811252243246881, 0.5988850751645446, 0.6401843996644799};

// Whether each of count points (x, y, z contiguous) is inside the closed mesh
// scene.objects[object]: out[k] = 1 when the ray from point k along
// contains_direction crosses that mesh an odd number of times at t > 0 (exact
// parity; a point within rounding distance of the surface may go either way).
// Throws std::invalid_argument when the object is not a closed mesh (is_closed once
// its vertices are welded by position: weld_vertices in mesh_info.h).
void contains(const Scene& scene, const SceneBvh& bvh, const double* points, std::size_t count, int object,
              std::uint8_t* out, const CancelFlag* cancel = nullptr);

// The check contains makes first: throws std::invalid_argument, saying why, unless
// scene.objects[object] is a closed mesh. It welds the mesh's vertices (a pass over the
// whole mesh), so a caller that asks about one mesh many times may make it once.
void require_closed_mesh(const Scene& scene, int object);

// contains without require_closed_mesh, for a caller that has made that check on this
// very object of the scene bvh was built from (an object does not change once added).
void contains_in_checked_mesh(const SceneBvh& bvh, const double* points, std::size_t count, int object,
                              std::uint8_t* out, const CancelFlag* cancel = nullptr);

// Whether every edge of the mesh is shared by exactly two triangles, which run it
// in opposite directions, by vertex index: distinct vertices at the same position
// are distinct (weld them first), and a triangle that repeats a vertex, or an
// index out of range, makes the mesh not closed. An empty mesh is closed.
bool is_closed(const Mesh& mesh);

}  // namespace raycast
