#pragma once
// A scene: one camera and a list of objects.

#include <cstddef>
#include <variant>
#include <vector>

#include "raycast/camera.h"
#include "raycast/mesh.h"
#include "raycast/plane.h"
#include "raycast/sphere.h"
#include "raycast/triangle.h"

namespace raycast {

// Any object of a scene. A mesh counts as one object for the id image.
using Object = std::variant<Sphere, Plane, Triangle, Mesh>;

// What the scene file describes.
struct Scene {
  Camera camera;
  std::vector<Object> objects;
};

// The number of triangles in the scene: mesh triangles plus triangle objects.
std::size_t count_triangles(const Scene& scene);

}  // namespace raycast
