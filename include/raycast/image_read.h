#pragma once
// Reading PNG images back (stb_image): for comparing renders with reference images.

#include <filesystem>

#include "raycast/render.h"

namespace raycast {

// Reads an 8-bit PNG with its own channel count (1 grey, 3 RGB, ...). Throws
// InputError naming the file when it cannot be read or decoded.
Image load_png(const std::filesystem::path& path);

}  // namespace raycast
