// Fuzz target: scene JSON parsing and validation.

#include "fuzz_support.h"
#include "raycast/scene_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return raycast::fuzz::run_one([&] {
    // Mesh paths resolve into a folder that does not exist: loading them must fail cleanly.
    raycast::parse_scene(raycast::fuzz::as_text(data, size), "fuzz.json", "/nonexistent-raycast-fuzz");
  });
}
