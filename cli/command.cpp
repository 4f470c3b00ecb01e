#include "command.h"

#include "raycast/error.h"

namespace raycast::cli {

namespace fs = std::filesystem;

fs::path default_scene_path() {
  std::error_code error;
  const fs::path binary_folder = fs::read_symlink("/proc/self/exe", error).parent_path();
  for (const fs::path& candidate : {binary_folder / "scenes" / "default.json",
                                    binary_folder / ".." / "share" / "raycast" / "scenes" / "default.json"})
    if (fs::exists(candidate, error)) return candidate;
  throw InputError("default scene", "", "not found next to the raycast binary; give a scene file");
}

}  // namespace raycast::cli
