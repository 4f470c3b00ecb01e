// Fuzz target: ASCII STL parsing (every input is made to start with "solid").

#include "fuzz_support.h"
#include "raycast/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return raycast::fuzz::run_one([&] {
    raycast::LoadLimits limits;
    limits.max_triangles = 100'000;
    raycast::parse_stl("solid " + raycast::fuzz::as_text(data, size), "fuzz.stl", limits);
  });
}
