#include "raycast/atomic_write.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include <unistd.h>

#include "raycast/error.h"

namespace raycast {

namespace {

// Writes the bytes to a new file and flushes them to disk; throws InputError on any failure.
void write_file(const std::filesystem::path& path, const std::vector<unsigned char>& bytes,
                const std::filesystem::path& shown_as) {
  std::FILE* out = std::fopen(path.c_str(), "wb");
  if (out == nullptr)
    throw InputError(shown_as.string(), "", std::string("cannot be written (") + std::strerror(errno) + ")");
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), out) == bytes.size() &&
                       std::fflush(out) == 0 && ::fsync(fileno(out)) == 0;
  const int write_errno = errno;
  const bool closed = std::fclose(out) == 0;
  if (!written || !closed)
    throw InputError(shown_as.string(), "", std::string("write failed (") +
                                              std::strerror(written ? errno : write_errno) + ")");
}

}  // namespace

AtomicFileGroup::~AtomicFileGroup() {
  std::error_code ignored;
  for (const auto& temporary : temporaries_) std::filesystem::remove(temporary, ignored);
}

void AtomicFileGroup::add(const std::filesystem::path& path, const std::vector<unsigned char>& bytes) {
  // Same folder as the target, so the rename in commit() cannot cross file systems.
  std::filesystem::path temporary = path;
  temporary.replace_filename("." + path.filename().string() + ".tmp-" + std::to_string(::getpid()));
  temporaries_.push_back(temporary);
  targets_.push_back(path);
  write_file(temporary, bytes, path);
}

void AtomicFileGroup::commit() {
  for (std::size_t k = 0; k < targets_.size(); ++k) {
    std::error_code error;
    std::filesystem::rename(temporaries_[k], targets_[k], error);
    if (error) throw InputError(targets_[k].string(), "", "cannot be written (" + error.message() + ")");
  }
  temporaries_.clear();
  targets_.clear();
}

void write_files_atomically(const std::vector<PendingFile>& files) {
  AtomicFileGroup group;
  for (const PendingFile& file : files) group.add(file.path, file.encode());
  group.commit();
}

}  // namespace raycast
