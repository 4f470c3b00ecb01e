#pragma once
// Loading triangle meshes: STL (binary and ASCII), OBJ, PLY and glTF 2.0.

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

#include "raycast/limits.h"
#include "raycast/mesh.h"

namespace raycast {

// Reads a mesh, choosing the format by the file's extension (.stl, .obj, .ply, .gltf, .glb).
// Throws InputError naming the file and the problem.
Mesh load_mesh(const std::filesystem::path& path, const LoadLimits& limits = {});

// STL lists a point again in every triangle that meets there. The reader shares one
// vertex among the corners with the same coordinate bits within each block of this many
// triangles (numbered in order of first appearance, blocks end to end): most of a full
// weld's saving in memory without its cost in time, every coordinate exactly the file's.
inline constexpr std::size_t stl_block_triangles = 20'000;

// Reads an STL file, binary or ASCII: binary when its size is 84 + 50 n for the
// triangle count n in its header, ASCII when it starts with "solid".
Mesh load_stl(const std::filesystem::path& path, const LoadLimits& limits = {});

// Parses STL bytes already in memory; `file` names them in errors.
Mesh parse_stl(std::string_view bytes, const std::string& file, const LoadLimits& limits = {});

// Parses Wavefront OBJ text (through tinyobjloader); `file` names it in errors.
Mesh parse_obj(const std::string& text, const std::string& file, const LoadLimits& limits = {});

// Parses PLY bytes, ASCII or binary (through Assimp); `file` names them in errors.
Mesh parse_ply(std::string_view bytes, const std::string& file, const LoadLimits& limits = {});

// Parses glTF 2.0 bytes, JSON (.gltf) or binary (.glb, told by its magic "glTF"), through
// tinygltf: every triangle primitive (triangles, strips, fans) of every mesh the default
// scene's nodes place, with the node transforms applied, joined in document order.
// External buffers are read from folder (none when folder is empty); `file` names the
// bytes in errors, which also name the glTF field.
Mesh parse_gltf(std::string_view bytes, const std::string& file, const std::filesystem::path& folder,
                const LoadLimits& limits = {});

// Writes a mesh as binary STL (float32 coordinates), for generated test meshes.
void save_stl(const Mesh& mesh, const std::filesystem::path& path);

}  // namespace raycast
