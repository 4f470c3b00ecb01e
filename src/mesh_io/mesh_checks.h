#pragma once
// Checks and file access shared by the mesh readers (internal to the library).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include <Eigen/Core>

#include "raycast/limits.h"

namespace raycast::detail {

// Throws InputError when a mesh would have more triangles than allowed or indexable.
void check_triangle_limit(long long count, long long max_triangles, const std::string& file);

// Is the corner finite and within max_coordinate (limits.h)?
bool is_valid_vertex(const Eigen::Vector3d& vertex);

// A mesh file opened for reading: checked to be a regular file (not a folder, FIFO or
// device) within limits.max_mesh_bytes, its size taken from the open file itself.
class MeshFile {
 public:
  // Opens path; throws InputError naming it when it cannot be read or is too large.
  MeshFile(const std::filesystem::path& path, const LoadLimits& limits);
  MeshFile(const MeshFile&) = delete;
  MeshFile& operator=(const MeshFile&) = delete;
  ~MeshFile();

  // The file's name as errors give it.
  const std::string& name() const { return name_; }

  // The file's size in bytes when it was opened.
  std::uint64_t size() const { return size_; }

  // Reads exactly count bytes at offset into buffer (safe from several threads at
  // once); throws InputError when the file ends early (it shrank) or reading fails.
  void read_at(std::uint64_t offset, std::size_t count, char* buffer) const;

  // The whole file, as many bytes as it had when opened.
  std::string read_all() const;

 private:
  std::string name_;
  int descriptor_ = -1;
  std::uint64_t size_ = 0;
};

}  // namespace raycast::detail
