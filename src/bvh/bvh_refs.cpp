// The build's first step: a reference (box and identity) for every bounded
// primitive of the scene, in parallel over mesh triangles.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <type_traits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "bvh_build_parts.h"

namespace raycast::detail {

namespace {

// The float box of double bounds, widened by pad and rounded outward.
Box outward_box(const double lower[3], const double upper[3], double pad) {
  Box box;
  for (int k = 0; k < 3; ++k) {
    box.lower[k] = round_down(lower[k] - pad);
    box.upper[k] = round_up(upper[k] + pad);
  }
  return box;
}

bool is_finite(const BvhPrimitive& p) {
  const int used = p.triangle == sphere_marker ? 4 : 9;
  const double* values = p.a;  // a, b, c are contiguous
  for (int k = 0; k < used; ++k)
    if (!std::isfinite(values[k])) return false;
  return true;
}

bool same_point(const double x[3], const double y[3]) {
  return x[0] == y[0] && x[1] == y[1] && x[2] == y[2];
}

// Double bounds of a primitive.
void primitive_bounds(const BvhPrimitive& p, double lower[3], double upper[3]) {
  if (p.triangle == sphere_marker) {
    for (int k = 0; k < 3; ++k) lower[k] = p.a[k] - p.b[0], upper[k] = p.a[k] + p.b[0];
    return;
  }
  for (int k = 0; k < 3; ++k) {
    lower[k] = std::min({p.a[k], p.b[k], p.c[k]});
    upper[k] = std::max({p.a[k], p.b[k], p.c[k]});
  }
}

// The reference of one primitive: dropped when it can never be hit (two equal
// corners: the edge functions cancel exactly), loose when its data is not finite,
// else with its float box rounded outward (the pad comes later).
PrimitiveRef make_ref(const BvhPrimitive& p) {
  PrimitiveRef ref{Box::empty(), p.object, p.triangle};
  if (!is_finite(p)) {
    ref.object = loose_code(p.object);
  } else if (p.triangle != sphere_marker &&
             (same_point(p.a, p.b) || same_point(p.b, p.c) || same_point(p.c, p.a))) {
    ref.object = -1;
  } else {
    double lower[3], upper[3];
    primitive_bounds(p, lower, upper);
    ref.box = outward_box(lower, upper, 0);
  }
  return ref;
}

}  // namespace

// The exact-test data of one bounded primitive of the scene.
BvhPrimitive primitive_at(const Scene& scene, std::int32_t object, std::int32_t triangle) {
  BvhPrimitive p{};
  p.object = object;
  p.triangle = triangle;
  const Object& shape = scene.objects[object];
  if (const auto* mesh = std::get_if<Mesh>(&shape)) {
    const auto& corner = mesh->triangles[triangle];
    for (int k = 0; k < 3; ++k) {
      p.a[k] = mesh->vertices[corner[0]][k];
      p.b[k] = mesh->vertices[corner[1]][k];
      p.c[k] = mesh->vertices[corner[2]][k];
    }
  } else if (const auto* single = std::get_if<Triangle>(&shape)) {
    for (int k = 0; k < 3; ++k)
      p.a[k] = single->corners[0][k], p.b[k] = single->corners[1][k], p.c[k] = single->corners[2][k];
  } else {
    const auto& sphere = std::get<Sphere>(shape);
    for (int k = 0; k < 3; ++k) p.a[k] = sphere.center[k];
    p.b[0] = sphere.radius;
  }
  return p;
}

// References to the scene's bounded primitives in object order (mesh triangles
// in index order); planes go to bvh.planes, non-finite primitives to bvh.loose.
PrimitiveRefs make_refs(const Scene& scene, SceneBvh& bvh) {
  std::vector<std::size_t> offsets;
  std::size_t total = 0;
  for (std::size_t object = 0; object < scene.objects.size(); ++object) {
    offsets.push_back(total);
    if (const auto* plane = std::get_if<Plane>(&scene.objects[object]))
      bvh.planes.push_back({*plane, static_cast<std::int32_t>(object)});
    else if (const auto* mesh = std::get_if<Mesh>(&scene.objects[object]))
      total += mesh->triangles.size();
    else
      ++total;
  }
  PrimitiveRefs refs(total);  // unwritten until the parallel fill
  std::atomic<bool> all_boxed{true};
  for (std::size_t object = 0; object < scene.objects.size(); ++object) {
    const auto id = static_cast<std::int32_t>(object);
    if (std::holds_alternative<Plane>(scene.objects[object])) continue;
    if (const auto* mesh = std::get_if<Mesh>(&scene.objects[object])) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh->triangles.size(), 16384),
                        [&](const tbb::blocked_range<std::size_t>& range) {
                          bool boxed = true;
                          for (std::size_t t = range.begin(); t != range.end(); ++t) {
                            PrimitiveRef& ref = refs[offsets[object] + t];
                            ref = make_ref(primitive_at(scene, id, static_cast<std::int32_t>(t)));
                            boxed = boxed && ref.object >= 0;
                          }
                          if (!boxed) all_boxed = false;
                        });
    } else {
      const bool sphere = std::holds_alternative<Sphere>(scene.objects[object]);
      refs[offsets[object]] = make_ref(primitive_at(scene, id, sphere ? sphere_marker : -1));
      if (refs[offsets[object]].object < 0) all_boxed = false;
    }
  }
  if (all_boxed) return refs;  // nothing dropped or loose: no serial pass over them all
  // Keep the boxed ones, in order.
  std::size_t kept = 0;
  for (const PrimitiveRef& ref : refs) {
    if (ref.object <= -2) bvh.loose.push_back(primitive_at(scene, loose_code(ref.object), ref.triangle));
    if (ref.object >= 0) refs[kept++] = ref;
  }
  refs.resize(kept);
  refs.shrink_to_fit();
  return refs;
}

}  // namespace raycast::detail
