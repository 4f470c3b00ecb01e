#include <charconv>
#include <cmath>
#include <cstring>

#include "mesh_checks.h"
#include "raycast/error.h"
#include "raycast/mesh_io.h"

namespace raycast {

using detail::check_triangle_limit;
using detail::is_valid_vertex;

namespace {

constexpr std::size_t stl_header_bytes = 84;    // 80-byte header + uint32 triangle count
constexpr std::size_t stl_triangle_bytes = 50;  // normal, 3 corners (float32), uint16

float read_float32(const char* bytes) {
  float value;
  std::memcpy(&value, bytes, sizeof value);  // STL is little-endian, as is x86-64
  return value;
}

Mesh parse_binary_stl(std::string_view bytes, std::size_t count, const std::string& file) {
  Mesh mesh;
  mesh.vertices.reserve(3 * count);
  mesh.triangles.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    const char* record = bytes.data() + stl_header_bytes + k * stl_triangle_bytes;
    std::array<std::int32_t, 3> corner_ids{};
    for (int corner = 0; corner < 3; ++corner) {
      Eigen::Vector3d vertex;
      for (int axis = 0; axis < 3; ++axis)
        vertex[axis] = read_float32(record + 12 + 12 * corner + 4 * axis);
      if (!is_valid_vertex(vertex))
        throw InputError(file, "triangle " + std::to_string(k), "corner coordinates must be finite and at most 1e60 in magnitude");
      corner_ids[corner] = static_cast<std::int32_t>(mesh.vertices.size());
      mesh.vertices.push_back(vertex);
    }
    mesh.triangles.push_back(corner_ids);
  }
  return mesh;
}

// Reads whitespace-separated tokens of an ASCII STL, tracking the line for errors.
class StlTokens {
 public:
  StlTokens(std::string_view text, const std::string& file) : text_(text), file_(file) {}

  bool at_end() {
    skip_space();
    return position_ == text_.size();
  }

  std::string_view next() {
    skip_space();
    const std::size_t start = position_;
    while (position_ < text_.size() && !is_space(text_[position_])) ++position_;
    return text_.substr(start, position_ - start);
  }

  void expect(std::string_view keyword) {
    const std::string_view token = next();
    if (token != keyword) fail("expected \"" + std::string(keyword) + "\", got " + quote(token));
  }

  double number() {
    const std::string_view token = next();
    double value = 0;
    const auto result = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty() || result.ec != std::errc() || result.ptr != token.data() + token.size() ||
        !std::isfinite(value))
      fail("expected a finite number, got " + quote(token));
    return value;
  }

  void skip_line() {
    while (position_ < text_.size() && text_[position_] != '\n') ++position_;
  }

  [[noreturn]] void fail(const std::string& problem) const {
    throw InputError(file_, "line " + std::to_string(line_), "malformed ASCII STL: " + problem);
  }

 private:
  static bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }
  static std::string quote(std::string_view token) {
    if (token.empty()) return "the end of the file";
    return "\"" + std::string(token.substr(0, 40)) + "\"";
  }
  void skip_space() {
    while (position_ < text_.size() && is_space(text_[position_])) {
      if (text_[position_] == '\n') ++line_;
      ++position_;
    }
  }

  std::string_view text_;
  const std::string& file_;
  std::size_t position_ = 0;
  int line_ = 1;
};

// solid NAME / facet normal x y z / outer loop / vertex x y z (3x) / endloop / endfacet / endsolid.
Mesh parse_ascii_stl(std::string_view text, const std::string& file, long long max_triangles) {
  Mesh mesh;
  StlTokens tokens(text, file);
  tokens.expect("solid");
  tokens.skip_line();  // the solid's name
  while (true) {
    const std::string_view keyword = tokens.next();
    if (keyword == "endsolid") {
      tokens.skip_line();
      if (tokens.at_end()) break;
      tokens.expect("solid");  // files may hold several solids
      tokens.skip_line();
      continue;
    }
    if (keyword != "facet")
      tokens.fail("expected \"facet\" or \"endsolid\", got " +
                  (keyword.empty() ? std::string("the end of the file") : "\"" + std::string(keyword.substr(0, 40)) + "\""));
    check_triangle_limit(static_cast<long long>(mesh.triangles.size()) + 1, max_triangles, file);
    tokens.expect("normal");
    for (int axis = 0; axis < 3; ++axis) tokens.number();  // recomputed from the corners
    tokens.expect("outer");
    tokens.expect("loop");
    std::array<std::int32_t, 3> corner_ids{};
    for (int corner = 0; corner < 3; ++corner) {
      tokens.expect("vertex");
      Eigen::Vector3d vertex;
      for (int axis = 0; axis < 3; ++axis) vertex[axis] = tokens.number();
      if (!is_valid_vertex(vertex)) tokens.fail("vertex coordinates must be at most 1e60 in magnitude");
      corner_ids[corner] = static_cast<std::int32_t>(mesh.vertices.size());
      mesh.vertices.push_back(vertex);
    }
    mesh.triangles.push_back(corner_ids);
    tokens.expect("endloop");
    tokens.expect("endfacet");
  }
  return mesh;
}

bool starts_with_solid(std::string_view bytes) {
  const std::size_t start = bytes.find_first_not_of(" \t\r\n");
  return start != std::string_view::npos && bytes.substr(start, 5) == "solid";
}

}  // namespace

Mesh parse_stl(std::string_view bytes, const std::string& file, const LoadLimits& limits) {
  if (bytes.size() >= stl_header_bytes) {
    std::uint32_t count = 0;
    std::memcpy(&count, bytes.data() + 80, sizeof count);
    const std::uint64_t expected = stl_header_bytes + std::uint64_t{count} * stl_triangle_bytes;
    if (expected == bytes.size()) {
      check_triangle_limit(count, limits.max_triangles, file);
      return parse_binary_stl(bytes, count, file);
    }
    if (!starts_with_solid(bytes))
      throw InputError(file, "", "binary STL header says " + std::to_string(count) +
                                     " triangles (" + std::to_string(expected) +
                                     " bytes) but the file has " + std::to_string(bytes.size()) +
                                     " bytes: truncated or not an STL file");
  } else if (!starts_with_solid(bytes)) {
    throw InputError(file, "", "not an STL file: " + std::to_string(bytes.size()) +
                                   " bytes is too short for a binary STL and it does not start with \"solid\"");
  }
  return parse_ascii_stl(bytes, file, limits.max_triangles);
}

}  // namespace raycast
