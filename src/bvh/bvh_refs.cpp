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

bool same_point(const double x[3], const double y[3]) {
  return x[0] == y[0] && x[1] == y[1] && x[2] == y[2];
}

bool all_finite(const double* values, int count) {
  bool finite = true;
  for (int k = 0; k < count; ++k) finite &= std::isfinite(values[k]);
  return finite;
}

// The reference of one triangle (corners a, b, c): dropped when it can never be hit (two
// equal corners: the edge functions cancel exactly), loose when a corner is not finite,
// else with its float box rounded outward (the pad comes later).
PrimitiveRef make_triangle_ref(const double a[3], const double b[3], const double c[3], std::int32_t object,
                               std::int32_t triangle) {
  PrimitiveRef ref{Box::empty(), object, triangle};
  if (!(all_finite(a, 3) && all_finite(b, 3) && all_finite(c, 3))) {
    ref.object = loose_code(object);
  } else if (same_point(a, b) || same_point(b, c) || same_point(c, a)) {
    ref.object = -1;
  } else {
    double lower[3], upper[3];
    for (int k = 0; k < 3; ++k) {
      lower[k] = std::min({a[k], b[k], c[k]});
      upper[k] = std::max({a[k], b[k], c[k]});
    }
    ref.box = outward_box(lower, upper, 0);
  }
  return ref;
}

// The reference of one primitive (a sphere: loose when its data is not finite, else boxed).
PrimitiveRef make_ref(const BvhPrimitive& p) {
  if (p.triangle != sphere_marker) return make_triangle_ref(p.a, p.b, p.c, p.object, p.triangle);
  PrimitiveRef ref{Box::empty(), p.object, p.triangle};
  if (!(all_finite(p.a, 3) && std::isfinite(p.b[0]))) {
    ref.object = loose_code(p.object);
  } else {
    double lower[3], upper[3];
    for (int k = 0; k < 3; ++k) lower[k] = p.a[k] - p.b[0], upper[k] = p.a[k] + p.b[0];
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

void prefetch_primitive(const Scene& scene, std::int32_t object, std::int32_t triangle, bool corners) {
  const auto* mesh = std::get_if<Mesh>(&scene.objects[static_cast<std::size_t>(object)]);
  if (mesh == nullptr) return;  // a triangle object or a sphere: its data is in the object itself
  const auto& indices = mesh->triangles[static_cast<std::size_t>(triangle)];
  if (!corners) {
    __builtin_prefetch(&indices);
    return;
  }
  for (int k = 0; k < 3; ++k) __builtin_prefetch(mesh->vertices[static_cast<std::size_t>(indices[k])].data());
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
                          // (Straight from the vertices: primitive_at's full record is not needed here.)
                          for (std::size_t t = range.begin(); t != range.end(); ++t) {
                            const auto& corner = mesh->triangles[t];
                            PrimitiveRef& ref = refs[offsets[object] + t];
                            ref = make_triangle_ref(mesh->vertices[corner[0]].data(), mesh->vertices[corner[1]].data(),
                                                    mesh->vertices[corner[2]].data(), id, static_cast<std::int32_t>(t));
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
