#include <algorithm>
#include <array>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <utility>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "mesh_checks.h"
#include "raycast/error.h"
#include "raycast/mesh_io.h"

namespace raycast {

using detail::check_triangle_limit;
using detail::is_valid_vertex;

namespace {

constexpr std::size_t stl_header_bytes = 84;    // 80-byte header + uint32 triangle count
constexpr std::size_t stl_triangle_bytes = 50;  // normal, 3 corners (float32), uint16

// Triangles per unit of parallel work and per block of shared vertices (mesh_io.h): a
// megabyte of records, read and converted while it is still in the cache.
constexpr std::size_t records_per_chunk = stl_block_triangles;

constexpr std::size_t no_bad_triangle = std::numeric_limits<std::size_t>::max();

// A float's magnitude is at most FLT_MAX, far below max_coordinate: a float corner is
// valid (is_valid_vertex) exactly when it is finite.
static_assert(std::numeric_limits<float>::max() < max_coordinate);

// The vertices of one block of triangles (stl_block_triangles, mesh_io.h): one per
// distinct corner, by coordinate bits (+0 and -0 stay apart, so every coordinate is the
// file's), in order of first appearance. The table stays at most half full (at most
// 2^17 slots for a whole block of a binary file: in cache).
template <typename Coordinate>
class BlockVertices {
 public:
  using Corner = std::array<Coordinate, 3>;

  // Forgets the block's vertices; the table is sized for expected_corners (it grows
  // when a block brings more), so that a small file does not pay for a big table.
  void clear(std::size_t expected_corners) {
    slot_bits_ = minimum_slot_bits;
    while ((std::size_t{1} << slot_bits_) < 2 * expected_corners) ++slot_bits_;
    slots_.assign(std::size_t{1} << slot_bits_, empty_slot);
    vertices_.clear();
  }

  // The block's vertex index of corner, made new when the block has not had it.
  std::int32_t vertex_of(const Corner& corner) {
    for (std::size_t slot = slot_of(corner);; slot = (slot + 1) & (slots_.size() - 1)) {
      const std::int32_t vertex = slots_[slot];
      if (vertex == empty_slot) {
        const auto added = static_cast<std::int32_t>(vertices_.size());
        vertices_.push_back(corner);
        slots_[slot] = added;
        if (2 * vertices_.size() > slots_.size()) grow();  // keep it at most half full
        return added;
      }
      if (std::memcmp(&vertices_[static_cast<std::size_t>(vertex)], &corner, sizeof corner) == 0) return vertex;
    }
  }

  // Hands over the block's vertices (the next clear() starts a new list).
  std::vector<Corner> take_vertices() { return std::exchange(vertices_, {}); }

 private:
  using Bits = std::conditional_t<sizeof(Coordinate) == 4, std::uint32_t, std::uint64_t>;
  static constexpr std::int32_t empty_slot = -1;
  static constexpr int minimum_slot_bits = 4;

  std::size_t slot_of(const Corner& corner) const {
    std::uint64_t hash = 0;
    for (const Coordinate coordinate : corner) {
      Bits bits;
      std::memcpy(&bits, &coordinate, sizeof bits);
      hash = (hash ^ bits) * 0x9E3779B97F4A7C15ull;  // Fibonacci hashing: the top bits mix every input bit
    }
    return static_cast<std::size_t>(hash >> (64 - slot_bits_));
  }

  // Doubles the table and puts every vertex back.
  void grow() {
    ++slot_bits_;
    slots_.assign(std::size_t{1} << slot_bits_, empty_slot);
    for (std::size_t v = 0; v < vertices_.size(); ++v) {
      std::size_t slot = slot_of(vertices_[v]);
      while (slots_[slot] != empty_slot) slot = (slot + 1) & (slots_.size() - 1);
      slots_[slot] = static_cast<std::int32_t>(v);
    }
  }

  int slot_bits_ = minimum_slot_bits;
  std::vector<std::int32_t> slots_ = std::vector<std::int32_t>(std::size_t{1} << minimum_slot_bits, empty_slot);
  std::vector<Corner> vertices_;
};

// Fills triangles first .. first + count - 1 of mesh (sized for every triangle) from
// their records, as indices into block's vertices (cleared first). Returns the first
// triangle with a corner that is not finite, or no_bad_triangle.
std::size_t convert_records(const char* records, std::size_t first, std::size_t count, Mesh& mesh,
                            BlockVertices<float>& block) {
  block.clear(3 * count);
  std::array<std::int32_t, 3>* triangles = mesh.triangles.data() + first;
  for (std::size_t k = 0; k < count; ++k) {
    std::array<BlockVertices<float>::Corner, 3> corners;  // STL is little-endian, as is x86-64
    std::memcpy(corners.data(), records + k * stl_triangle_bytes + 12, sizeof corners);
    bool finite = true;
    for (const auto& corner : corners)
      for (const float coordinate : corner) finite &= std::isfinite(coordinate);
    if (!finite) return first + k;
    for (int corner = 0; corner < 3; ++corner) triangles[k][corner] = block.vertex_of(corners[corner]);
  }
  return no_bad_triangle;
}

// Converts count records in blocks of records_per_chunk on every core; records_of(first,
// n, buffer) yields a pointer to records first .. first + n - 1 (reading them into buffer
// if it must). Then the blocks' vertices are laid end to end, in block order, and each
// block's triangles shifted to them: the result does not depend on the threads' order,
// and the error names the first bad triangle of the file.
template <typename RecordsOf>
Mesh convert_binary_stl(std::size_t count, const std::string& file, const RecordsOf& records_of) {
  Mesh mesh;
  mesh.triangles.resize(count);
  const std::size_t chunks = (count + records_per_chunk - 1) / records_per_chunk;
  std::vector<std::vector<BlockVertices<float>::Corner>> chunk_vertices(chunks);
  std::atomic<std::size_t> first_bad{no_bad_triangle};
  tbb::enumerable_thread_specific<std::vector<char>> buffers;
  tbb::enumerable_thread_specific<BlockVertices<float>> blocks;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1), [&](const tbb::blocked_range<std::size_t>& range) {
    std::vector<char>& buffer = buffers.local();
    BlockVertices<float>& block = blocks.local();
    for (std::size_t chunk = range.begin(); chunk != range.end(); ++chunk) {
      const std::size_t first = chunk * records_per_chunk;
      if (first > first_bad.load(std::memory_order_relaxed)) return;  // an earlier triangle is already bad
      const std::size_t n = std::min(records_per_chunk, count - first);
      const std::size_t bad = convert_records(records_of(first, n, buffer), first, n, mesh, block);
      std::size_t seen = first_bad.load(std::memory_order_relaxed);
      while (bad < seen && !first_bad.compare_exchange_weak(seen, bad, std::memory_order_relaxed)) {
      }
      chunk_vertices[chunk] = block.take_vertices();
    }
  });
  if (first_bad != no_bad_triangle)
    throw InputError(file, "triangle " + std::to_string(first_bad.load()),
                     "corner coordinates must be finite and at most 1e60 in magnitude");
  std::vector<std::size_t> chunk_start(chunks + 1, 0);
  for (std::size_t chunk = 0; chunk < chunks; ++chunk)
    chunk_start[chunk + 1] = chunk_start[chunk] + chunk_vertices[chunk].size();
  mesh.vertices.resize(chunk_start[chunks]);  // Eigen leaves them uninitialised: each page is first touched by its writer
  tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t chunk) {
    const auto& vertices = chunk_vertices[chunk];
    for (std::size_t v = 0; v < vertices.size(); ++v)
      mesh.vertices[chunk_start[chunk] + v] = Eigen::Vector3d(vertices[v][0], vertices[v][1], vertices[v][2]);
    const auto shift = static_cast<std::int32_t>(chunk_start[chunk]);
    const std::size_t first = chunk * records_per_chunk;
    for (std::size_t k = first; k < std::min(first + records_per_chunk, count); ++k)
      for (std::int32_t& vertex : mesh.triangles[k]) vertex += shift;
    chunk_vertices[chunk] = {};
  });
  return mesh;
}

Mesh parse_binary_stl(std::string_view bytes, std::size_t count, const std::string& file) {
  return convert_binary_stl(count, file, [&](std::size_t first, std::size_t, std::vector<char>&) {
    return bytes.data() + stl_header_bytes + first * stl_triangle_bytes;
  });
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
  // Corners shared within blocks of records_per_chunk triangles, as in a binary STL.
  BlockVertices<double> block;
  std::size_t block_first_triangle = 0;
  const auto close_block = [&] {
    const auto shift = static_cast<std::int32_t>(mesh.vertices.size());
    for (std::size_t k = block_first_triangle; k < mesh.triangles.size(); ++k)
      for (std::int32_t& vertex : mesh.triangles[k]) vertex += shift;
    for (const auto& corner : block.take_vertices()) mesh.vertices.emplace_back(corner[0], corner[1], corner[2]);
    block.clear(0);
    block_first_triangle = mesh.triangles.size();
  };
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
      corner_ids[corner] = block.vertex_of({vertex.x(), vertex.y(), vertex.z()});
    }
    mesh.triangles.push_back(corner_ids);
    if (mesh.triangles.size() - block_first_triangle == records_per_chunk) close_block();
    tokens.expect("endloop");
    tokens.expect("endfacet");
  }
  close_block();
  return mesh;
}

// The triangle count in a binary STL header.
std::uint32_t header_count(const char* header) {
  std::uint32_t count = 0;
  std::memcpy(&count, header + 80, sizeof count);
  return count;
}

// Binary STL is recognised by its size: 84 + 50 n bytes for the n in its header.
bool is_binary_size(std::uint32_t count, std::uint64_t size) {
  return stl_header_bytes + std::uint64_t{count} * stl_triangle_bytes == size;
}

InputError size_mismatch(const std::string& file, std::uint32_t count, std::uint64_t size) {
  const std::uint64_t expected = stl_header_bytes + std::uint64_t{count} * stl_triangle_bytes;
  return InputError(file, "", "binary STL header says " + std::to_string(count) + " triangles (" +
                                  std::to_string(expected) + " bytes) but the file has " + std::to_string(size) +
                                  " bytes: truncated or not an STL file");
}

bool starts_with_solid(std::string_view bytes) {
  const std::size_t start = bytes.find_first_not_of(" \t\r\n");
  return start != std::string_view::npos && bytes.substr(start, 5) == "solid";
}

}  // namespace

Mesh parse_stl(std::string_view bytes, const std::string& file, const LoadLimits& limits) {
  if (bytes.size() >= stl_header_bytes) {
    const std::uint32_t count = header_count(bytes.data());
    if (is_binary_size(count, bytes.size())) {
      check_triangle_limit(count, limits.max_triangles, file);
      return parse_binary_stl(bytes, count, file);
    }
    if (!starts_with_solid(bytes)) throw size_mismatch(file, count, bytes.size());
  } else if (!starts_with_solid(bytes)) {
    throw InputError(file, "", "not an STL file: " + std::to_string(bytes.size()) +
                                   " bytes is too short for a binary STL and it does not start with \"solid\"");
  }
  return parse_ascii_stl(bytes, file, limits.max_triangles);
}

// A binary STL is read straight from the file into the mesh, a chunk of records per
// task, without a copy of the whole file; anything else is read whole and parsed as
// parse_stl parses it (the same detection, checks and errors).
Mesh load_stl(const std::filesystem::path& path, const LoadLimits& limits) {
  const detail::MeshFile file(path, limits);
  if (file.size() >= stl_header_bytes) {
    char header[stl_header_bytes];
    file.read_at(0, sizeof header, header);
    const std::uint32_t count = header_count(header);
    if (is_binary_size(count, file.size())) {
      check_triangle_limit(count, limits.max_triangles, file.name());
      return convert_binary_stl(count, file.name(), [&](std::size_t first, std::size_t n, std::vector<char>& buffer) {
        buffer.resize(n * stl_triangle_bytes);
        file.read_at(stl_header_bytes + first * stl_triangle_bytes, buffer.size(), buffer.data());
        return static_cast<const char*>(buffer.data());
      });
    }
  }
  return parse_stl(file.read_all(), file.name(), limits);
}

}  // namespace raycast
