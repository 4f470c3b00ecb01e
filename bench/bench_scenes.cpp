#include "bench_scenes.h"

#include <limits>
#include <random>
#include <type_traits>

#include "raycast/mesh_gen.h"
#include "raycast/mesh_io.h"

namespace raycast::bench {

namespace {

Scene knot_scene(int along, int around, bool room) {
  Scene scene;
  scene.camera = make_camera({0.3, -0.6, 3.0}, {-0.1, 0.2, -1}, {0, 1, 0}, 1, 1.6, 0.9);
  scene.objects.push_back(make_torus_knot(2, 3, 1, 0.3, along, around));
  if (room) {  // five walls of a room around the knot
    scene.objects.push_back(Plane{{0, 0, -1.5}, {0, 0, 1}});
    scene.objects.push_back(Plane{{-2.5, 0, 0}, {1, 0, 0}});
    scene.objects.push_back(Plane{{2.5, 0, 0}, {-1, 0, 0}});
    scene.objects.push_back(Plane{{0, -2, 0}, {0, 1, 0}});
    scene.objects.push_back(Plane{{0, 2, 0}, {0, -1, 0}});
  } else {
    scene.objects.push_back(Plane{{0, 0, -1.5}, {0, 0, 1}});
    scene.objects.push_back(Sphere{{1.2, 0.9, 0.2}, 0.35});
  }
  return scene;
}

Scene open_scene() {
  Scene scene;
  scene.camera = make_camera({0.3, -0.6, 3.0}, {-0.1, 0.2, -1}, {0, 1, 0}, 1, 1.6, 0.9);
  return scene;
}

}  // namespace

std::vector<BenchScene> generated_scenes() {
  return {
      {"empty", [] { return open_scene(); }},
      {"one plane",
       [] {
         Scene scene = open_scene();
         scene.objects.push_back(Plane{{0, -1, 0}, {0, 1, 0.2}});
         return scene;
       }},
      {"closed 1k + 5 planes", [] { return knot_scene(50, 10, true); }},
      {"closed 20k", [] { return knot_scene(500, 20, false); }},
      {"closed 330k", [] { return knot_scene(2750, 60, false); }},
      {"closed 5.2M", [] { return knot_scene(26200, 100, false); }},  // a 262 MB binary STL
      {"height field 2M",
       [] {
         Scene scene;
         scene.camera = make_camera({0, -2.2, 1.4}, {0, 2.2, -1.4}, {0, 0, 1}, 1, 1.6, 0.9);
         scene.objects.push_back(make_height_field(1000, 3));
         return scene;
       }},
      {"soup 200k",
       [] {
         Scene scene;
         scene.camera = make_camera({0.5, 0.5, 2.6}, {0, 0, -1}, {0, 1, 0}, 1, 1.6, 0.9);
         scene.objects.push_back(make_random_soup(200000, 4));
         return scene;
       }},
  };
}

PreparedScene prepare_scene(Scene scene, const std::string& name, const std::filesystem::path& folder) {
  PreparedScene prepared;
  prepared.triangles = static_cast<double>(count_triangles(scene));
  prepared.mesh_files.resize(scene.objects.size());
  std::string stem;
  for (const char c : name) stem += std::isalnum(static_cast<unsigned char>(c)) ? c : '-';
  for (std::size_t k = 0; k < scene.objects.size(); ++k)
    if (auto* mesh = std::get_if<Mesh>(&scene.objects[k])) {
      prepared.mesh_files[k] = folder / (stem + "-" + std::to_string(k) + ".stl");
      save_stl(*mesh, prepared.mesh_files[k]);
      *mesh = Mesh{};
    }
  prepared.skeleton = std::move(scene);
  return prepared;
}

Scene load_prepared_scene(const PreparedScene& prepared) {
  Scene scene = prepared.skeleton;
  for (std::size_t k = 0; k < prepared.mesh_files.size(); ++k)
    if (!prepared.mesh_files[k].empty()) scene.objects[k] = load_mesh(prepared.mesh_files[k]);
  return scene;
}

RaySet make_random_rays(const Scene& scene, std::size_t count, std::uint64_t seed) {
  Eigen::Vector3d lower = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d upper = -lower;
  const auto enclose = [&](const Eigen::Vector3d& p) { lower = lower.cwiseMin(p), upper = upper.cwiseMax(p); };
  for (const Object& object : scene.objects)
    std::visit(
        [&](const auto& shape) {
          using Shape = std::decay_t<decltype(shape)>;
          if constexpr (std::is_same_v<Shape, Sphere>) {
            enclose(shape.center - Eigen::Vector3d::Constant(shape.radius));
            enclose(shape.center + Eigen::Vector3d::Constant(shape.radius));
          } else if constexpr (std::is_same_v<Shape, Triangle>) {
            for (const auto& corner : shape.corners) enclose(corner);
          } else if constexpr (std::is_same_v<Shape, Mesh>) {
            for (const auto& vertex : shape.vertices) enclose(vertex);
          } else {
            enclose(shape.point);
          }
        },
        object);
  if (!(lower.array() <= upper.array()).all()) lower = upper = scene.camera.eye;
  // A box flat in some axis (a scene of planes only) grows to a unit around it.
  for (int axis = 0; axis < 3; ++axis)
    if (!(upper[axis] - lower[axis] > 1e-3)) lower[axis] -= 0.5, upper[axis] += 0.5;

  RaySet set;
  set.rays.resize(count);
  set.origins.resize(3 * count);
  set.directions.resize(3 * count);
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> normal(0, 1);
  for (std::size_t k = 0; k < count; ++k) {
    Eigen::Vector3d origin, direction;
    for (int axis = 0; axis < 3; ++axis) origin[axis] = lower[axis] + (upper[axis] - lower[axis]) * unit(random);
    do {
      for (int axis = 0; axis < 3; ++axis) direction[axis] = normal(random);
    } while (direction.norm() < 1e-6);
    direction.normalize();
    set.rays[k] = Ray{origin, direction};
    for (int axis = 0; axis < 3; ++axis) {
      set.origins[3 * k + axis] = static_cast<float>(origin[axis]);
      set.directions[3 * k + axis] = static_cast<float>(direction[axis]);
    }
  }
  return set;
}

}  // namespace raycast::bench
