#pragma once
// The C++ side of raycast.Scene: a scene, and its BVH built at the first query after a change.

#include <memory>
#include <mutex>
#include <shared_mutex>
#include <utility>

#include "raycast/bvh.h"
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
};

}  // namespace raycast_python
