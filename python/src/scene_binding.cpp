// raycast._core.Scene: objects added in order, and every query of the C++ library on
// them. Arguments arrive as float64 / int64 arrays from the Python layer
// (python/raycast/_scene.py), which shapes, broadcasts and converts them once.

#include <memory>
#include <stdexcept>
#include <string>
#include <variant>

#include <nanobind/stl/array.h>
#include <nanobind/stl/filesystem.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/unique_ptr.h>

#include "arrays.h"
#include "bindings.h"
#include "checks.h"
#include "raycast/cast_rays.h"
#include "raycast/image_read.h"
#include "raycast/limits.h"
#include "raycast/mesh_io.h"
#include "raycast/ray_queries.h"
#include "raycast/render.h"
#include "raycast/scene_io.h"
#include "output_cache.h"
#include "run_query.h"
#include "scene_handle.h"

namespace raycast_python {

using namespace nb::literals;

namespace {

// Rays from this many on run on a helper thread so that Ctrl-C can stop them.
constexpr std::size_t large_batch = 1 << 16;

// (n, 3) rows of doubles, any row stride (0 broadcasts one row), unit column stride.
using RowsView = nb::ndarray<const double, nb::ndim<2>, nb::device::cpu>;
// (n,) doubles, any stride (0 broadcasts one value).
using ValuesView = nb::ndarray<const double, nb::ndim<1>, nb::device::cpu>;

std::size_t row_stride(const RowsView& rows, std::size_t count, const char* name) {
  if (rows.shape(0) != count || rows.shape(1) != 3 || rows.stride(1) != 1 || rows.stride(0) < 0)
    throw std::invalid_argument(std::string(name) + ": internal layout error (expected (n, 3) rows)");
  return static_cast<std::size_t>(rows.stride(0));
}

std::size_t value_stride(const ValuesView& values, std::size_t count, const char* name) {
  if (values.shape(0) != count || values.stride(0) < 0)
    throw std::invalid_argument(std::string(name) + ": internal layout error (expected (n,) values)");
  return static_cast<std::size_t>(values.stride(0));
}

// The library's view of the arrays, read in place.
raycast::RayBatch batch_of(const RowsView& origins, const RowsView& directions, const ValuesView& t_min,
                           const ValuesView& t_max) {
  raycast::RayBatch batch;
  batch.count = directions.shape(0);
  batch.origins = origins.data();
  batch.origin_stride = row_stride(origins, batch.count, "origins");
  batch.directions = directions.data();
  batch.direction_stride = row_stride(directions, batch.count, "directions");
  batch.t_min = t_min.data();
  batch.t_min_stride = value_stride(t_min, batch.count, "t_min");
  batch.t_max = t_max.data();
  batch.t_max_stride = value_stride(t_max, batch.count, "t_max");
  return batch;
}

// An uninitialised array of n values (numpy's empty), owned by the returned array.
template <typename T>
std::pair<T*, nb::ndarray<nb::numpy, T>> empty_array(std::initializer_list<std::size_t> shape) {
  std::size_t size = 1;
  for (std::size_t extent : shape) size *= extent;
  T* data = static_cast<T*>(allocate_output(size * sizeof(T)));
  nb::capsule release(data, [](void* p) noexcept { release_output(p); });
  return {data, nb::ndarray<nb::numpy, T>(data, shape, release)};
}

raycast::Accelerator accelerator_of(const std::string& name) {
  if (name == "bvh") return raycast::Accelerator::bvh;
  if (name == "exhaustive") return raycast::Accelerator::exhaustive;
  throw std::invalid_argument("accelerator: expected 'bvh' or 'exhaustive', got '" + name + "'");
}

// A query with one value of type T per ray (occluded, count_intersections): the batch
// checked, then query(bvh, batch, out, cancel) run without the GIL.
template <typename T, typename Query>
nb::ndarray<nb::numpy, T> per_ray_query(SceneHandle& h, const raycast::RayBatch& batch, int threads, Query query) {
  auto [out, array] = empty_array<T>({batch.count});
  run_query(threads, batch.count >= large_batch, [&](const raycast::CancelFlag* cancel) {
    std::shared_lock lock(h.objects_lock);
    raycast::check_ray_batch(batch);
    query(h.current_bvh(), batch, out, cancel);
  });
  return array;
}

int add_object(SceneHandle& handle, raycast::Object object) {
  std::unique_lock lock(handle.objects_lock);
  if (handle.scene.objects.size() >= static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument("scene: too many objects");
  handle.scene.objects.push_back(std::move(object));
  handle.bvh.reset();
  return static_cast<int>(handle.scene.objects.size() - 1);
}

raycast::Mesh make_mesh(const RowsIn& vertices, const FacesIn& faces) {
  const std::size_t n = vertices.shape(0), m = faces.shape(0);
  if (m > static_cast<std::size_t>(raycast::LoadLimits{}.max_triangles) ||
      n > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument("faces: more triangles or vertices than a mesh may hold");
  raycast::Mesh mesh;
  mesh.vertices.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    for (int axis = 0; axis < 3; ++axis) {
      const double x = vertices(k, axis);
      if (!std::isfinite(x) || std::abs(x) > raycast::max_coordinate)
        throw std::invalid_argument("vertices: row " + std::to_string(k) +
                                    " has a value that is not finite or exceeds 1e60 in magnitude");
      mesh.vertices[k][axis] = x;
    }
  }
  mesh.triangles.resize(m);
  for (std::size_t k = 0; k < m; ++k)
    for (int corner = 0; corner < 3; ++corner) {
      const std::int64_t index = faces(k, corner);
      if (index < 0 || static_cast<std::size_t>(index) >= n)
        throw std::invalid_argument("faces: row " + std::to_string(k) + " has vertex index " + std::to_string(index) +
                                    ", out of range for " + std::to_string(n) + " vertices");
      mesh.triangles[k][corner] = static_cast<std::int32_t>(index);
    }
  return mesh;
}

std::string object_type(const raycast::Object& object) {
  return std::visit(
      [](const auto& shape) -> std::string {
        using Shape = std::decay_t<decltype(shape)>;
        if constexpr (std::is_same_v<Shape, raycast::Sphere>) return "sphere";
        else if constexpr (std::is_same_v<Shape, raycast::Plane>) return "plane";
        else if constexpr (std::is_same_v<Shape, raycast::Triangle>) return "triangle";
        else return "mesh";
      },
      object);
}

}  // namespace

void bind_scene(nb::module_& m) {
  nb::class_<SceneHandle>(m, "Scene", "A scene: a camera and objects, in order; an object's index is its position.")
      .def(nb::init<>(), "An empty scene with the default camera.")
      .def("add_sphere",
           [](SceneHandle& h, const std::array<double, 3>& center, double radius) {
             return add_object(h, raycast::Sphere{checked_vector(center, "center"), checked_size(radius, "radius")});
           },
           "center"_a, "radius"_a, "Adds a sphere; returns its object index.")
      .def("add_plane",
           [](SceneHandle& h, const std::array<double, 3>& point, const std::array<double, 3>& normal) {
             return add_object(h, raycast::Plane{checked_vector(point, "point"),
                                                 checked_direction(normal, "normal").normalized()});
           },
           "point"_a, "normal"_a, "Adds the plane through point with that normal (normalised); returns its index.")
      .def("add_triangle",
           [](SceneHandle& h, const std::array<double, 3>& a, const std::array<double, 3>& b,
              const std::array<double, 3>& c) {
             return add_object(h, raycast::Triangle{{checked_vector(a, "a"), checked_vector(b, "b"), checked_vector(c, "c")}});
           },
           "a"_a, "b"_a, "c"_a, "Adds the triangle (a, b, c); its normal is normalize((b - a) x (c - a)).")
      .def("add_mesh",
           [](SceneHandle& h, const RowsIn& vertices, const FacesIn& faces) {
             return add_object(h, make_mesh(vertices, faces));
           },
           "vertices"_a, "faces"_a,
           "Adds a triangle mesh, one object: vertices (n, 3) float64, faces (m, 3) int64 indices.")
      .def("__len__", [](SceneHandle& h) {
             std::shared_lock lock(h.objects_lock);
             return h.scene.objects.size();
           }, "The number of objects.")
      .def("object_type",
           [](SceneHandle& h, int index) {
             std::shared_lock lock(h.objects_lock);
             if (index < 0 || static_cast<std::size_t>(index) >= h.scene.objects.size())
               throw std::invalid_argument("object: no object " + std::to_string(index) + " in a scene of " +
                                           std::to_string(h.scene.objects.size()));
             return object_type(h.scene.objects[index]);
           },
           "object"_a, "The type of object k: 'sphere', 'plane', 'triangle' or 'mesh'.")
      .def_prop_ro("triangle_count", [](SceneHandle& h) {
             std::shared_lock lock(h.objects_lock);
             return raycast::count_triangles(h.scene);
           }, "Mesh triangles plus triangle objects.")
      .def_prop_rw("camera",
           [](SceneHandle& h) {
             std::shared_lock lock(h.objects_lock);
             return h.scene.camera;
           },
           [](SceneHandle& h, const raycast::Camera& camera) {
             std::unique_lock lock(h.objects_lock);
             h.scene.camera = camera;
           },
           "The scene's camera (a raycast.Camera).")
      .def("cast_rays",
           [](SceneHandle& h, const RowsView& origins, const RowsView& directions, const ValuesView& t_min,
              const ValuesView& t_max, int threads, const std::string& accelerator, std::size_t image_width) {
             const raycast::Accelerator search = accelerator_of(accelerator);
             raycast::RayBatch batch = batch_of(origins, directions, t_min, t_max);
             batch.image_width = image_width;
             const std::size_t n = batch.count;
             auto [t, t_array] = empty_array<double>({n});
             auto [object, object_array] = empty_array<std::int32_t>({n});
             auto [primitive, primitive_array] = empty_array<std::int32_t>({n});
             auto [uv, uv_array] = empty_array<double>({n, 2});
             auto [normal, normal_array] = empty_array<double>({n, 3});
             const raycast::HitArrays out{t, object, primitive, uv, normal};
             run_query(threads, n >= large_batch, [&](const raycast::CancelFlag* cancel) {
               std::shared_lock lock(h.objects_lock);
               // (cast_rays checks the rays itself, range by range as it traces them.)
               static const raycast::SceneBvh no_bvh;
               const raycast::SceneBvh& bvh = search == raycast::Accelerator::bvh ? h.current_bvh() : no_bvh;
               raycast::cast_rays(h.scene, bvh, batch, out, cancel, search);
             });
             return nb::make_tuple(t_array, object_array, primitive_array, uv_array, normal_array);
           },
           "origins"_a, "directions"_a, "t_min"_a, "t_max"_a, "threads"_a = 0, "accelerator"_a = "bvh",
           "image_width"_a = 0,
           "First hits of (n, 3) rays: (t, object, primitive, uv, normal) arrays (see raycast.Scene.cast_rays).")
      .def("occluded",
           [](SceneHandle& h, const RowsView& origins, const RowsView& directions, const ValuesView& t_min,
              const ValuesView& t_max, int threads) {
             return per_ray_query<std::uint8_t>(h, batch_of(origins, directions, t_min, t_max), threads,
                                                [](const auto&... arguments) { raycast::occluded(arguments...); });
           },
           "origins"_a, "directions"_a, "t_min"_a, "t_max"_a, "threads"_a = 0,
           "Any hit within [t_min, t_max] of (n, 3) rays: uint8 0 / 1 (see raycast.Scene.occluded).")
      .def("count_intersections",
           [](SceneHandle& h, const RowsView& origins, const RowsView& directions, const ValuesView& t_min,
              const ValuesView& t_max, int threads) {
             return per_ray_query<std::int32_t>(h, batch_of(origins, directions, t_min, t_max), threads,
                                                [](const auto&... arguments) { raycast::count_intersections(arguments...); });
           },
           "origins"_a, "directions"_a, "t_min"_a, "t_max"_a, "threads"_a = 0,
           "Crossings within [t_min, t_max] of (n, 3) rays, exact parity (see raycast.Scene.count_intersections).")
      .def("list_intersections",
           [](SceneHandle& h, const RowsView& origins, const RowsView& directions, const ValuesView& t_min,
              const ValuesView& t_max, int threads) {
             const raycast::RayBatch batch = batch_of(origins, directions, t_min, t_max);
             raycast::IntersectionList list;
             run_query(threads, batch.count >= large_batch, [&](const raycast::CancelFlag* cancel) {
               std::shared_lock lock(h.objects_lock);
               raycast::check_ray_batch(batch);
               list = raycast::list_intersections(h.current_bvh(), batch, cancel);
             });
             const std::size_t rays = list.offsets.size(), crossings = list.t.size();
             return nb::make_tuple(to_numpy(std::move(list.offsets), {rays}), to_numpy(std::move(list.t), {crossings}),
                                   to_numpy(std::move(list.object), {crossings}),
                                   to_numpy(std::move(list.primitive), {crossings}));
           },
           "origins"_a, "directions"_a, "t_min"_a, "t_max"_a, "threads"_a = 0,
           "Every crossing of (n, 3) rays in CSR form: (offsets, t, object, primitive).")
      .def("contains",
           [](SceneHandle& h, const RowsIn& points, int object, int threads) {
             const std::size_t n = points.shape(0);
             auto [out, array] = empty_array<std::uint8_t>({n});
             run_query(threads, n >= large_batch, [&](const raycast::CancelFlag* cancel) {
               std::shared_lock lock(h.objects_lock);
               if (object < 0 || static_cast<std::size_t>(object) >= h.scene.objects.size())
                 throw std::invalid_argument("object: no object " + std::to_string(object) + " in a scene of " +
                                             std::to_string(h.scene.objects.size()));
               h.require_closed_mesh(object);
               raycast::contains_in_checked_mesh(h.current_bvh(), points.data(), n, object, out, cancel);
             });
             return array;
           },
           "points"_a, "object"_a, "threads"_a = 0,
           "Whether (n, 3) points are inside the closed mesh `object`: uint8 0 / 1 (see raycast.Scene.contains).")
      .def("render",
           [](SceneHandle& h, int width, int height, std::optional<raycast::Camera> camera, int threads) {
             if (width <= 0 || height <= 0)
               throw std::invalid_argument("width, height: must be positive, got " + std::to_string(width) + " x " +
                                           std::to_string(height));
             if (static_cast<long long>(width) * height > raycast::default_max_pixels)
               throw std::invalid_argument("width, height: more than " + std::to_string(raycast::default_max_pixels) +
                                           " pixels");
             raycast::RenderOptions options;
             options.width = width;
             options.height = height;
             raycast::Images images;
             run_query(threads, false, [&](const raycast::CancelFlag*) {
               std::shared_lock lock(h.objects_lock);
               images = raycast::render(h.scene, h.current_bvh(), camera ? *camera : h.scene.camera, options);
             });
             const std::size_t w = width, hh = height;
             return nb::make_tuple(to_numpy(std::move(images.id.pixels), {hh, w, 3}),
                                   to_numpy(std::move(images.depth.pixels), {hh, w}),
                                   to_numpy(std::move(images.normal.pixels), {hh, w, 3}));
           },
           "width"_a, "height"_a, "camera"_a = nb::none(), "threads"_a = 0,
           "The course's id, depth and normal images as uint8 arrays (H, W, 3), (H, W), (H, W, 3).");

  m.def("load_scene",
        [](const std::filesystem::path& path) { return std::make_unique<SceneHandle>(raycast::load_scene(path)); },
        "path"_a, "Reads a scene file (the course JSON) and the meshes it names. Raises InputError.");
  m.def("load_mesh",
        [](const std::filesystem::path& path) {
          raycast::Mesh mesh = raycast::load_mesh(path);
          const std::size_t n = mesh.vertices.size(), t = mesh.triangles.size();
          std::vector<double> vertices(3 * n);
          for (std::size_t k = 0; k < n; ++k)
            for (int axis = 0; axis < 3; ++axis) vertices[3 * k + axis] = mesh.vertices[k][axis];
          std::vector<std::int32_t> faces(3 * t);
          for (std::size_t k = 0; k < t; ++k)
            for (int corner = 0; corner < 3; ++corner) faces[3 * k + corner] = mesh.triangles[k][corner];
          return nb::make_tuple(to_numpy(std::move(vertices), {n, 3}), to_numpy(std::move(faces), {t, 3}));
        },
        "path"_a, "Reads a mesh file (.stl, .obj, .ply): (vertices (n, 3) float64, faces (m, 3) int32). Raises InputError.");
  m.def("read_png",
        [](const std::filesystem::path& path) {
          raycast::Image image = raycast::load_png(path);
          const std::size_t h = image.height, w = image.width, c = image.channels;
          if (c == 1) return to_numpy(std::move(image.pixels), {h, w});
          return to_numpy(std::move(image.pixels), {h, w, c});
        },
        "path"_a, "Reads an 8-bit PNG as a uint8 array (H, W) or (H, W, C), to compare renders with images.");
}

}  // namespace raycast_python
