#pragma once
// Embree 3 as a comparison backend for the benchmark (never linked into the library).

#include <cstddef>
#include <memory>

#include "raycast/render.h"
#include "raycast/scene.h"

namespace raycast::bench {

// How Embree is asked for first hits.
enum class EmbreeMode { single, packet16 };

// One scene committed to Embree: triangles as triangle geometry, spheres as user
// geometry; planes stay outside and are tested in double, as in raycast.
struct EmbreeScene;

// Deleter for the opaque scene.
struct EmbreeSceneDeleter {
  void operator()(EmbreeScene* scene) const;
};

// Builds the Embree scene with RTC_BUILD_QUALITY_HIGH on `threads` threads.
std::unique_ptr<EmbreeScene, EmbreeSceneDeleter> build_embree_scene(const Scene& scene, int threads);

// Bytes Embree holds for the scene (its own vertex and index copies and the BVH).
std::size_t embree_memory_bytes(const EmbreeScene& scene);

// Renders like raycast::render (same viewing rays, min_t = 1, same colours) through Embree.
Images render_embree(const Scene& scene, const EmbreeScene& embree, const RenderOptions& options,
                     EmbreeMode mode);

}  // namespace raycast::bench
