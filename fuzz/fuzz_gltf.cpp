// Fuzz target: glTF 2.0 parsing (tinygltf, JSON and .glb) and raycast's checks of the
// model: node trees, accessors, buffer views, indices. External files are refused
// (no folder), so only the bytes given are read. tinygltf itself is Debian's shared
// library, not instrumented: the coverage that guides the fuzzer is raycast's reader.

#include "fuzz_support.h"
#include "raycast/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return raycast::fuzz::run_one([&] {
    raycast::LoadLimits limits;
    limits.max_triangles = 100'000;
    raycast::parse_gltf(raycast::fuzz::as_text(data, size), "fuzz.gltf", "", limits);
  });
}
