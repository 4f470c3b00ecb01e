#pragma once
// Loading scenes: the course's JSON format, validated field by field.

#include <filesystem>
#include <string>

#include "raycast/limits.h"
#include "raycast/scene.h"

namespace raycast {

// Reads a scene file and every mesh it names (paths relative to the scene file).
// Throws InputError naming the file, the JSON path of the field and the problem.
Scene load_scene(const std::filesystem::path& path, const LoadLimits& limits = {});

// Parses scene JSON text; `file` names it in errors and `folder` resolves mesh paths.
Scene parse_scene(const std::string& text, const std::string& file,
                  const std::filesystem::path& folder, const LoadLimits& limits = {});

}  // namespace raycast
