#pragma once
// Writing several files as one step: all of them or none (images, float data, cameras.json).

#include <filesystem>
#include <functional>
#include <vector>

namespace raycast {

// A group of files that appear together or not at all. add() writes a file's bytes to a
// temporary name in the target's folder and flushes them; commit() renames every
// temporary into place. A group destroyed before commit() (an error on the way)
// removes its temporaries, so earlier files stay as they were. Errors are InputErrors
// naming the file and the problem.
class AtomicFileGroup {
 public:
  AtomicFileGroup() = default;
  AtomicFileGroup(const AtomicFileGroup&) = delete;
  AtomicFileGroup& operator=(const AtomicFileGroup&) = delete;
  ~AtomicFileGroup();

  // Writes the bytes of the file that commit() will put at path.
  void add(const std::filesystem::path& path, const std::vector<unsigned char>& bytes);

  // Renames every file written by add() into place.
  void commit();

 private:
  std::vector<std::filesystem::path> targets_, temporaries_;
};

// One file to write: where, and how to make its bytes (called just before it is written,
// so that only one file's encoding is in memory at a time).
struct PendingFile {
  std::filesystem::path path;
  std::function<std::vector<unsigned char>()> encode;
};

// Writes all the files or none, through one AtomicFileGroup.
void write_files_atomically(const std::vector<PendingFile>& files);

}  // namespace raycast
