#include "raycast/scene.h"

namespace raycast {

std::size_t count_triangles(const Scene& scene) {
  std::size_t count = 0;
  for (const Object& object : scene.objects) {
    if (const auto* mesh = std::get_if<Mesh>(&object)) count += mesh->triangles.size();
    if (std::holds_alternative<Triangle>(object)) ++count;
  }
  return count;
}

}  // namespace raycast
