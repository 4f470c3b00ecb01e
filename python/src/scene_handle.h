#pragma once
// The C++ side of raycast.Scene: a scene, and its BVH built at the first query after a change.

#include <memory>
#include <mutex>
#include <shared_mutex>
#include <utility>
#include <vector>

#include "raycast/bvh.h"
#include "raycast/ray_queries.h"
#include "raycast/scene.h"

namespace raycast_python {

struct SceneHandle {
  SceneHandle() = default;
  explicit SceneHandle(raycast::Scene loaded) : scene(std::move(loaded)) {}

  raycast::Scene scene;
  std::unique_ptr<raycast::SceneBvh> bvh;  // null until a query needs it, and after every change
  std::shared_mutex objects_lock;          // queries share it; adding an object takes it alone
  std::mutex bvh_lock;                     // one thread builds the BVH, the others wait for it

  // The BVH of the current objects, built if needed (call with objects_lock held, shared).
  const raycast::SceneBvh& current_bvh() {
    std::lock_guard lock(bvh_lock);
    if (!bvh) bvh = std::make_unique<raycast::SceneBvh>(raycast::build_scene_bvh(scene));
    return *bvh;
  }

  // raycast::require_closed_mesh, made once per object: objects never change once added,
  // so a verdict of closed stands (a mesh found open is checked, and refused, every time).
  // Call with objects_lock held, shared.
  void require_closed_mesh(int object) {
    std::lock_guard lock(closed_lock);
    if (closed.size() < scene.objects.size()) closed.resize(scene.objects.size(), false);
    if (closed[static_cast<std::size_t>(object)]) return;
    raycast::require_closed_mesh(scene, object);
    closed[static_cast<std::size_t>(object)] = true;
  }

 private:
  std::mutex closed_lock;
  std::vector<bool> closed;  // per object: found closed
};

}  // namespace raycast_python
