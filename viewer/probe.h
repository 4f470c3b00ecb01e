#pragma once
// The probe: what one pixel's viewing ray hits first, exactly.

#include <nlohmann/json.hpp>

#include "raycast/scene.h"
#include "requests.h"

namespace raycast::viewer {

// The first hit (min_t = 1) of the viewing ray through the requested pixel, from the library's
// exact first_hit: {"row", "col", "hit": false} or with "object", "type", "triangle" (-1 unless
// a mesh), "t", "point", "normal". Doubles are written so that they read back bit for bit.
nlohmann::ordered_json probe_pixel(const Scene& scene, const ProbeRequest& request);

}  // namespace raycast::viewer
