// A strict PLY reader: ASCII, binary little- and big-endian; vertex x, y, z of any scalar
// type and the faces' vertex_indices (or vertex_index) list; every other element and
// property is read and skipped. raycast reads PLY itself because Debian's Assimp 5.2 PLY
// importer hangs, leaks and crashes on malformed files (inputs in fuzz/regressions/ply).

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <optional>

#include "mesh_checks.h"
#include "raycast/error.h"
#include "raycast/mesh_io.h"

namespace raycast {

namespace {

enum class PlyFormat { ascii, binary_little_endian, binary_big_endian };
enum class ScalarType { int8, uint8, int16, uint16, int32, uint32, float32, float64 };

struct PlyProperty {
  std::string name;
  ScalarType type;                 // of the value, or of each list item
  std::optional<ScalarType> list;  // the type of the list's count, for list properties
};

struct PlyElement {
  std::string name;
  std::uint64_t count;
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  PlyFormat format;
  std::vector<PlyElement> elements;
  std::size_t data_start;  // byte offset just past "end_header\n"
};

std::optional<ScalarType> parse_scalar_type(std::string_view name) {
  if (name == "char" || name == "int8") return ScalarType::int8;
  if (name == "uchar" || name == "uint8") return ScalarType::uint8;
  if (name == "short" || name == "int16") return ScalarType::int16;
  if (name == "ushort" || name == "uint16") return ScalarType::uint16;
  if (name == "int" || name == "int32") return ScalarType::int32;
  if (name == "uint" || name == "uint32") return ScalarType::uint32;
  if (name == "float" || name == "float32") return ScalarType::float32;
  if (name == "double" || name == "float64") return ScalarType::float64;
  return std::nullopt;
}

std::size_t scalar_bytes(ScalarType type) {
  switch (type) {
    case ScalarType::int8: case ScalarType::uint8: return 1;
    case ScalarType::int16: case ScalarType::uint16: return 2;
    case ScalarType::int32: case ScalarType::uint32: case ScalarType::float32: return 4;
    case ScalarType::float64: return 8;
  }
  return 0;
}

bool is_integer_type(ScalarType type) { return type != ScalarType::float32 && type != ScalarType::float64; }

// The range of an integer type, as doubles (exact for every type here).
std::pair<double, double> integer_range(ScalarType type) {
  switch (type) {
    case ScalarType::int8: return {-128, 127};
    case ScalarType::uint8: return {0, 255};
    case ScalarType::int16: return {-32768, 32767};
    case ScalarType::uint16: return {0, 65535};
    case ScalarType::int32: return {-2147483648.0, 2147483647.0};
    case ScalarType::uint32: return {0, 4294967295.0};
    default: return {0, 0};
  }
}

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t position = 0;
  while (position < line.size()) {
    while (position < line.size() && (line[position] == ' ' || line[position] == '\t')) ++position;
    const std::size_t start = position;
    while (position < line.size() && line[position] != ' ' && line[position] != '\t') ++position;
    if (position > start) words.push_back(line.substr(start, position - start));
  }
  return words;
}

PlyHeader parse_ply_header(std::string_view bytes, const std::string& file) {
  PlyHeader header{PlyFormat::ascii, {}, 0};
  bool has_format = false;
  std::size_t line_start = 0;
  for (int line_number = 1;; ++line_number) {
    const std::size_t line_end = bytes.find('\n', line_start);
    if (line_end == std::string_view::npos)
      throw InputError(file, "", "malformed PLY: the header has no \"end_header\" line");
    std::string_view line = bytes.substr(line_start, line_end - line_start);
    if (line.ends_with('\r')) line.remove_suffix(1);
    line_start = line_end + 1;
    const auto words = split_words(line);
    auto fail = [&](const std::string& problem) -> void {
      throw InputError(file, "header line " + std::to_string(line_number), "malformed PLY: " + problem);
    };
    if (line_number == 1) {
      if (line != "ply") fail("does not start with a \"ply\" line");
      continue;
    }
    if (words.empty() || words[0] == "comment" || words[0] == "obj_info") continue;
    if (words[0] == "end_header") {
      if (!has_format) fail("no \"format\" line before \"end_header\"");
      header.data_start = line_start;
      return header;
    }
    if (words[0] == "format") {
      if (words.size() != 3 || words[2] != "1.0") fail("expected \"format <ascii|binary_little_endian|binary_big_endian> 1.0\"");
      if (words[1] == "ascii") header.format = PlyFormat::ascii;
      else if (words[1] == "binary_little_endian") header.format = PlyFormat::binary_little_endian;
      else if (words[1] == "binary_big_endian") header.format = PlyFormat::binary_big_endian;
      else fail("unknown format \"" + std::string(words[1]) + "\"");
      has_format = true;
    } else if (words[0] == "element") {
      std::uint64_t count = 0;
      if (words.size() != 3 ||
          std::from_chars(words[2].data(), words[2].data() + words[2].size(), count).ptr != words[2].data() + words[2].size())
        fail("expected \"element <name> <count>\"");
      header.elements.push_back({std::string(words[1]), count, {}});
    } else if (words[0] == "property") {
      if (header.elements.empty()) fail("a property before any element");
      PlyProperty property;
      if (words.size() == 5 && words[1] == "list") {
        const auto count_type = parse_scalar_type(words[2]), item_type = parse_scalar_type(words[3]);
        if (!count_type || !item_type || !is_integer_type(*count_type)) fail("bad list property types");
        property = {std::string(words[4]), *item_type, count_type};
      } else if (words.size() == 3) {
        const auto type = parse_scalar_type(words[1]);
        if (!type) fail("unknown property type \"" + std::string(words[1]) + "\"");
        property = {std::string(words[2]), *type, std::nullopt};
      } else {
        fail("expected \"property <type> <name>\" or \"property list <type> <type> <name>\"");
      }
      header.elements.back().properties.push_back(property);
    } else {
      fail("unknown header keyword \"" + std::string(words[0].substr(0, 40)) + "\"");
    }
  }
}

// Reads the scalars of the data section one by one, in the header's format.
class PlyValues {
 public:
  PlyValues(std::string_view data, PlyFormat format, const std::string& file)
      : data_(data), format_(format), file_(file) {}

  // Where a value is, for error messages: built only when one is needed.
  struct Location {
    const std::string& element;
    std::uint64_t record;
  };

  double next(ScalarType type, Location where) {
    return format_ == PlyFormat::ascii ? next_text(type, where) : next_binary(type, where);
  }

 private:
  [[noreturn]] void fail(Location where, const std::string& problem) const {
    throw InputError(file_, "element " + where.element + " " + std::to_string(where.record),
                     "malformed PLY: " + problem);
  }

  double next_text(ScalarType type, Location where) {
    auto is_space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
    while (position_ < data_.size() && is_space(data_[position_])) ++position_;
    const std::size_t start = position_;
    while (position_ < data_.size() && !is_space(data_[position_])) ++position_;
    const std::string_view token = data_.substr(start, position_ - start);
    if (token.empty()) fail(where, "unexpected end of data");
    double value = 0;
    const auto result = std::from_chars(token.data(), token.data() + token.size(), value);
    if (result.ec != std::errc() || result.ptr != token.data() + token.size() || !std::isfinite(value))
      fail(where, "expected a finite number, got \"" + std::string(token.substr(0, 40)) + "\"");
    if (is_integer_type(type)) {
      const auto [lowest, highest] = integer_range(type);
      if (value != std::floor(value) || value < lowest || value > highest)
        fail(where, "expected an integer of the declared type, got \"" + std::string(token.substr(0, 40)) + "\"");
    }
    return value;
  }

  template <typename T>
  T read_raw() {
    T value;
    std::memcpy(&value, data_.data() + position_, sizeof value);
    position_ += sizeof value;
    if (format_ == PlyFormat::binary_big_endian) {
      auto bytes = std::bit_cast<std::array<unsigned char, sizeof(T)>>(value);
      std::reverse(bytes.begin(), bytes.end());
      value = std::bit_cast<T>(bytes);
    }
    return value;
  }

  double next_binary(ScalarType type, Location where) {
    if (data_.size() - position_ < scalar_bytes(type)) fail(where, "unexpected end of data");
    switch (type) {
      case ScalarType::int8: return read_raw<std::int8_t>();
      case ScalarType::uint8: return read_raw<std::uint8_t>();
      case ScalarType::int16: return read_raw<std::int16_t>();
      case ScalarType::uint16: return read_raw<std::uint16_t>();
      case ScalarType::int32: return read_raw<std::int32_t>();
      case ScalarType::uint32: return read_raw<std::uint32_t>();
      case ScalarType::float32: {
        const float value = read_raw<float>();
        if (!std::isfinite(value)) fail(where, "a value is not finite");
        return value;
      }
      case ScalarType::float64: {
        const double value = read_raw<double>();
        if (!std::isfinite(value)) fail(where, "a value is not finite");
        return value;
      }
    }
    return 0;
  }

  std::string_view data_;
  PlyFormat format_;
  const std::string& file_;
  std::size_t position_ = 0;
};

}  // namespace

Mesh parse_ply(std::string_view bytes, const std::string& file, const LoadLimits& limits) {
  const PlyHeader header = parse_ply_header(bytes, file);
  PlyValues values(bytes.substr(header.data_start), header.format, file);
  Mesh mesh;
  std::vector<std::int64_t> corner_ids;  // checked against the vertex count at the end
  long long triangle_count = 0;

  for (const PlyElement& element : header.elements) {
    const bool is_vertex = element.name == "vertex", is_face = element.name == "face";
    int axis_of[3] = {-1, -1, -1};  // property index of x, y, z
    int indices_property = -1;
    for (int k = 0; k < static_cast<int>(element.properties.size()); ++k) {
      const PlyProperty& property = element.properties[k];
      if (is_vertex && !property.list) {
        if (property.name == "x") axis_of[0] = k;
        if (property.name == "y") axis_of[1] = k;
        if (property.name == "z") axis_of[2] = k;
      }
      if (is_face && property.list && (property.name == "vertex_indices" || property.name == "vertex_index"))
        indices_property = k;
    }
    if (is_vertex && (axis_of[0] < 0 || axis_of[1] < 0 || axis_of[2] < 0) && element.count > 0)
      throw InputError(file, "element vertex", "malformed PLY: no x, y and z properties");
    if (is_face && indices_property < 0 && element.count > 0)
      throw InputError(file, "element face", "malformed PLY: no vertex_indices list property");
    // Float indices could hold values no integer type can, so they are refused outright.
    if (is_face && indices_property >= 0 && !is_integer_type(element.properties[indices_property].type))
      throw InputError(file, "element face", "malformed PLY: vertex_indices must have an integer type");

    // An element without properties has no data, whatever its count.
    if (element.properties.empty()) continue;
    // Records are read one at a time: a count larger than the data runs out of data
    // before it can run out of memory.
    for (std::uint64_t record = 0; record < element.count; ++record) {
      const PlyValues::Location where{element.name, record};
      auto where_text = [&] { return "element " + element.name + " " + std::to_string(record); };
      Eigen::Vector3d vertex(0, 0, 0);
      for (int k = 0; k < static_cast<int>(element.properties.size()); ++k) {
        const PlyProperty& property = element.properties[k];
        if (!property.list) {
          const double value = values.next(property.type, where);
          for (int axis = 0; axis < 3; ++axis)
            if (axis_of[axis] == k) vertex[axis] = value;
          continue;
        }
        const double length = values.next(*property.list, where);
        if (length < 0) throw InputError(file, where_text(), "malformed PLY: negative list length");
        const bool is_indices = k == indices_property;
        const std::size_t first_corner = corner_ids.size();
        for (double item = 0; item < length; ++item) {
          const double value = values.next(property.type, where);
          if (is_indices) corner_ids.push_back(static_cast<std::int64_t>(value));
        }
        if (!is_indices) continue;
        // A polygon of n corners becomes a fan of n - 2 triangles; fewer than 3 has no area.
        const std::size_t corners = corner_ids.size() - first_corner;
        if (corners < 3) {
          corner_ids.resize(first_corner);
          continue;
        }
        triangle_count += static_cast<long long>(corners) - 2;
        detail::check_triangle_limit(triangle_count, limits.max_triangles, file);
        if (corners == 3) continue;
        const std::int64_t a = corner_ids[first_corner];
        std::vector<std::int64_t> fan;
        for (std::size_t c = 1; c + 1 < corners; ++c)
          fan.insert(fan.end(), {a, corner_ids[first_corner + c], corner_ids[first_corner + c + 1]});
        corner_ids.resize(first_corner);
        corner_ids.insert(corner_ids.end(), fan.begin(), fan.end());
      }
      if (is_vertex) {
        if (!detail::is_valid_vertex(vertex))
          throw InputError(file, where_text(), "coordinates must be finite and at most 1e60 in magnitude");
        mesh.vertices.push_back(vertex);
      }
    }
  }

  mesh.triangles.reserve(corner_ids.size() / 3);
  for (std::size_t k = 0; k < corner_ids.size(); k += 3) {
    std::array<std::int32_t, 3> triangle{};
    for (int c = 0; c < 3; ++c) {
      const std::int64_t id = corner_ids[k + c];
      if (id < 0 || id >= static_cast<std::int64_t>(mesh.vertices.size()))
        throw InputError(file, "triangle " + std::to_string(k / 3),
                         "malformed PLY: refers to vertex " + std::to_string(id) + " of " +
                             std::to_string(mesh.vertices.size()));
      triangle[c] = static_cast<std::int32_t>(id);
    }
    mesh.triangles.push_back(triangle);
  }
  return mesh;
}

}  // namespace raycast
