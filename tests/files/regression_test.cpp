// Inputs the fuzzers found (fuzz/regressions/<target>/): each must now end in a clean
// InputError, quickly (CTest's timeout catches a hang).

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "raycast/error.h"
#include "raycast/mesh_io.h"

namespace raycast {
namespace {

namespace fs = std::filesystem;

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

TEST(FuzzRegressions, PlyInputsThatBrokeAssimpAreHandled) {
  const fs::path folder = fs::path(RAYCAST_SOURCE_DIR) / "fuzz" / "regressions" / "ply";
  int count = 0;
  for (const auto& entry : fs::directory_iterator(folder)) {
    ++count;
    try {
      // Either a mesh whose every corner index is in range...
      const Mesh mesh = parse_ply(read_bytes(entry.path()), entry.path().filename().string());
      for (const auto& triangle : mesh.triangles)
        for (std::int32_t id : triangle)
          ASSERT_TRUE(id >= 0 && static_cast<std::size_t>(id) < mesh.vertices.size()) << entry.path();
    } catch (const InputError& error) {
      // ...or a message that names the file.
      EXPECT_EQ(error.file(), entry.path().filename().string());
    }
  }
  EXPECT_GE(count, 3);  // the hang, the leak and the crash
}

}  // namespace
}  // namespace raycast
