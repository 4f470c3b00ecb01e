#include "raycast/mesh_io.h"

#include <cerrno>
#include <cstring>
#include <fstream>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mesh_checks.h"
#include "raycast/error.h"

namespace raycast {

namespace {

// Unshared corners of this many triangles still fit the int32 vertex indices.
constexpr long long max_indexable_triangles = 715'827'882;

}  // namespace

void detail::check_triangle_limit(long long count, long long max_triangles, const std::string& file) {
  if (count > max_indexable_triangles)
    throw InputError(file, "", std::to_string(count) + " triangles exceed the most raycast can index (" +
                                   std::to_string(max_indexable_triangles) + ")");
  if (count > max_triangles)
    throw InputError(file, "", std::to_string(count) + " triangles exceed the limit of " +
                                   std::to_string(max_triangles) +
                                   " (raise it with --max-triangles)");
}

// Mesh corners obey the same bound as scene coordinates (see limits.h).
bool detail::is_valid_vertex(const Eigen::Vector3d& vertex) {
  return vertex.allFinite() && vertex.cwiseAbs().maxCoeff() <= max_coordinate;
}

namespace {

void check_file_is_readable(const std::filesystem::path& path) {
  std::error_code error;
  if (std::filesystem::is_directory(path, error))
    throw InputError(path.string(), "", "is a folder, not a mesh file");
  const auto status = std::filesystem::status(path, error);
  if (!std::filesystem::exists(status))
    throw InputError(path.string(), "", "cannot be read (no such file)");
  // A FIFO or device could block the reader forever or never end.
  if (!std::filesystem::is_regular_file(status))
    throw InputError(path.string(), "", "is not a regular file");
}

}  // namespace

detail::MeshFile::MeshFile(const std::filesystem::path& path, const LoadLimits& limits) : name_(path.string()) {
  check_file_is_readable(path);
  descriptor_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);  // never blocks on a FIFO put in its place
  if (descriptor_ < 0) throw InputError(name_, "", "cannot be read (" + std::string(std::strerror(errno)) + ")");
  // The size and kind of the file just opened, not of whatever the path named a moment ago.
  struct stat status {};
  if (::fstat(descriptor_, &status) != 0 || !S_ISREG(status.st_mode)) {
    ::close(descriptor_);
    throw InputError(name_, "", "is not a regular file");
  }
  size_ = static_cast<std::uint64_t>(status.st_size);
  if (size_ > static_cast<std::uint64_t>(limits.max_mesh_bytes)) {
    ::close(descriptor_);
    throw InputError(name_, "", std::to_string(size_) + " bytes exceed the limit of " +
                                    std::to_string(limits.max_mesh_bytes) +
                                    " bytes per mesh file (raise it with --max-mesh-bytes)");
  }
}

detail::MeshFile::~MeshFile() { ::close(descriptor_); }

void detail::MeshFile::read_at(std::uint64_t offset, std::size_t count, char* buffer) const {
  while (count > 0) {
    const ssize_t got = ::pread(descriptor_, buffer, count, static_cast<off_t>(offset));
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) throw InputError(name_, "", "read failed (" + std::string(std::strerror(errno)) + ")");
    if (got == 0)
      throw InputError(name_, "", "read failed: the file ended at byte " + std::to_string(offset) + " of " +
                                      std::to_string(size_) + " (it changed while being read)");
    buffer += got, offset += static_cast<std::uint64_t>(got), count -= static_cast<std::size_t>(got);
  }
}

std::string detail::MeshFile::read_all() const {
  std::string bytes(size_, '\0');
  read_at(0, bytes.size(), bytes.data());
  return bytes;
}

namespace {

std::string read_file(const std::filesystem::path& path, const LoadLimits& limits) {
  return detail::MeshFile(path, limits).read_all();
}

std::string lower_extension(const std::filesystem::path& path) {
  std::string extension = path.extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return extension;
}

}  // namespace

Mesh load_mesh(const std::filesystem::path& path, const LoadLimits& limits) {
  const std::string extension = lower_extension(path);
  if (extension == ".stl") return load_stl(path, limits);
  if (extension == ".obj") return parse_obj(read_file(path, limits), path.string(), limits);
  if (extension == ".ply") return parse_ply(read_file(path, limits), path.string(), limits);
  if (extension == ".gltf" || extension == ".glb")
    return parse_gltf(read_file(path, limits), path.string(), path.parent_path().empty() ? "." : path.parent_path(), limits);
  throw InputError(path.string(), "", "unknown mesh format \"" + extension + "\" (expected .stl, .obj, .ply, .gltf or .glb)");
}

void save_stl(const Mesh& mesh, const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path.string(), "", "cannot be written (" + std::string(std::strerror(errno)) + ")");
  const std::string header(80, ' ');
  out.write(header.data(), 80);
  const auto count = static_cast<std::uint32_t>(mesh.triangles.size());
  out.write(reinterpret_cast<const char*>(&count), sizeof count);
  for (const auto& corner : mesh.triangles) {
    float record[12] = {};  // the normal stays zero: readers recompute it
    for (int k = 0; k < 3; ++k)
      for (int axis = 0; axis < 3; ++axis)
        record[3 + 3 * k + axis] = static_cast<float>(mesh.vertices[corner[k]][axis]);
    out.write(reinterpret_cast<const char*>(record), sizeof record);
    const std::uint16_t attributes = 0;
    out.write(reinterpret_cast<const char*>(&attributes), sizeof attributes);
  }
  if (!out) throw InputError(path.string(), "", "write failed");
}

}  // namespace raycast
