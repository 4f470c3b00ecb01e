// Fuzz target: STL detection and binary STL parsing.

#include "fuzz_support.h"
#include "raycast/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return raycast::fuzz::run_one([&] {
    raycast::LoadLimits limits;
    limits.max_triangles = 100'000;
    raycast::parse_stl(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.stl", limits);
  });
}
