#pragma once
// Shared by the libFuzzer targets: bad input must end in InputError, nothing else.

#include <cstddef>
#include <cstdint>
#include <string>

#include "raycast/error.h"

namespace raycast::fuzz {

// Runs one input; InputError is the expected answer to bad input and is swallowed.
// Any other exception escapes, and libFuzzer reports it as a crash.
template <typename Body>
int run_one(Body&& body) {
  try {
    body();
  } catch (const InputError&) {
  }
  return 0;
}

inline std::string as_text(const std::uint8_t* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

}  // namespace raycast::fuzz
