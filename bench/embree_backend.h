#pragma once
// Embree 3 as the benchmark's comparison backend (never linked into the library),
// written the way Embree's documentation advises for this job: float rays generated
// straight into 16-wide packets of 4 x 4 pixels, tiles of pixels handed to oneTBB,
// the coherent context flag for primary rays, flush-to-zero and denormals-are-zero
// on every tracing thread.

#include <cstddef>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <embree3/rtcore.h>

#include "raycast/render.h"
#include "raycast/scene.h"

namespace raycast::bench {

// How Embree is asked for first hits.
enum class EmbreeMode {
  single,               // rtcIntersect1 per ray
  packet16_incoherent,  // rtcIntersect16, default (incoherent) context
  packet16_coherent,    // rtcIntersect16, RTC_INTERSECT_CONTEXT_FLAG_COHERENT
  stream_coherent,      // rtcIntersect1M over a whole tile, RTC_INTERSECT_CONTEXT_FLAG_COHERENT
};

// The name of a mode in the benchmark's output.
const char* mode_name(EmbreeMode mode);

// How spheres reach Embree.
enum class EmbreeSpheres {
  user_geometry,  // RTC_GEOMETRY_TYPE_USER with our float intersector
  round_points,   // Embree's own RTC_GEOMETRY_TYPE_SPHERE_POINT
};

// When the planes (no box, so kept outside Embree) are solved.
enum class EmbreePlanes {
  before,  // first, in float; the nearest becomes each ray's tfar
  after,   // after Embree, compared with its hit
};

// The choices made when the Embree scene is built.
struct EmbreeSettings {
  int threads = 2;
  RTCBuildQuality quality = RTC_BUILD_QUALITY_HIGH;
  EmbreeSpheres spheres = EmbreeSpheres::user_geometry;
  std::string device_config;  // extra rtcNewDevice settings, e.g. "max_isa=avx2"
};

// The choices made when rays are traced.
struct EmbreeTrace {
  EmbreeMode mode = EmbreeMode::packet16_coherent;
  int tile = 8;  // tile edge in pixels (a multiple of 4, at most 16), traced as 4 x 4 packets
  EmbreePlanes planes = EmbreePlanes::before;
};

// "rtcIntersect16 coherent, 8x8 tiles, planes before", for the benchmark's output.
std::string trace_name(const EmbreeTrace& trace);

// One scene committed (or about to be) to Embree. Triangles are triangle geometry,
// spheres as EmbreeSettings::spheres says, geometry id = object index; planes stay
// outside, in float.
struct EmbreeScene;

// Deleter for the opaque scene.
struct EmbreeSceneDeleter {
  void operator()(EmbreeScene* scene) const;
};
using EmbreeScenePtr = std::unique_ptr<EmbreeScene, EmbreeSceneDeleter>;

// Creates the device and the scene's geometry, not yet built. Object k's triangles
// come from mesh_files[k] when that path is given (a binary STL, read by a plain
// reader straight into Embree's buffers) and from scene.objects[k] otherwise.
// Throws std::runtime_error when a file cannot be read.
EmbreeScenePtr make_embree_scene(const Scene& scene, const EmbreeSettings& settings,
                                 const std::vector<std::filesystem::path>& mesh_files = {});

// Builds the acceleration structure (rtcCommitScene).
void commit_embree_scene(EmbreeScene& scene);

// Bytes Embree holds for the scene (its own vertex and index buffers and the BVH).
std::size_t embree_memory_bytes(const EmbreeScene& scene);

// Renders like raycast::render (the same camera, min_t = 1, the same colours, id,
// depth and normal as options.passes asks) through Embree.
Images render_embree(const EmbreeScene& scene, const Camera& camera, const RenderOptions& options,
                     const EmbreeTrace& trace);

// Arbitrary rays for the incoherent benchmark, in double (raycast's rays) and as the
// float rays Embree takes.
struct RaySet {
  std::vector<Ray> rays;
  std::vector<float> origins, directions;  // x, y, z of each ray, rounded to float
};

// First hits (t >= 0) of every ray through Embree: objects[k] the object hit
// (-1 for none) and t[k] its distance. trace.mode is single or packet16_incoherent
// (sixteen consecutive rays per packet); trace.tile is not used.
void intersect_embree(const EmbreeScene& scene, const RaySet& rays, const EmbreeTrace& trace, std::span<int> objects,
                      std::span<float> t);

}  // namespace raycast::bench
