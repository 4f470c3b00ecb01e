#pragma once
// The library's version.

namespace raycast {

// Semantic version of this release.
inline constexpr const char* version = "0.1.0";

}  // namespace raycast
