#pragma once
// The scene the viewer shows: loaded once, reloaded when its file or one of its meshes changes.

#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "raycast/bvh.h"
#include "raycast/limits.h"
#include "raycast/scene.h"

namespace raycast::viewer {

// One successful load: the scene, its BVH and the file's text (for "save with this camera").
struct LoadedScene {
  Scene scene;
  SceneBvh bvh;
  std::string text;              // the scene file as it was read
  Eigen::Vector3d pivot;         // the point the page orbits about: the command's --orbit centre
  std::uint64_t version = 0;     // 1 for the first load, +1 for each successful reload
};

// What the page is told about the scene.
struct SceneStatus {
  std::shared_ptr<const LoadedScene> scene;  // the last good load (never null)
  std::string error;                         // the last reload's one-line error; empty when it succeeded
  std::uint64_t attempts = 0;                // reloads tried, so that a new error is seen as new
};

// Loads a scene and keeps it current: a thread checks the scene file and the meshes it
// names (modification time and size) every poll interval and reloads when one changed.
// A failed reload keeps the last good scene and records the error, worded as
// `raycast render` words it.
class SceneWatch {
 public:
  // Loads the scene (throws InputError as load_scene does) and starts watching it.
  SceneWatch(std::filesystem::path path, const LoadLimits& limits);
  ~SceneWatch();
  SceneWatch(const SceneWatch&) = delete;
  SceneWatch& operator=(const SceneWatch&) = delete;

  // The current scene and the last reload's outcome.
  SceneStatus status() const;

  // The watched file's path.
  const std::filesystem::path& path() const { return path_; }

 private:
  // What a file looked like when last checked.
  struct FileStamp {
    std::filesystem::path path;
    std::filesystem::file_time_type time{};
    std::uintmax_t size = 0;
    bool exists = false;
    bool operator==(const FileStamp&) const = default;
  };

  std::shared_ptr<const LoadedScene> load(std::uint64_t version) const;
  std::vector<FileStamp> stamp_files() const;
  void watch(std::vector<FileStamp> seen);

  std::filesystem::path path_;
  LoadLimits limits_;
  mutable std::mutex mutex_;
  std::condition_variable stop_signal_;
  bool stopping_ = false;
  SceneStatus status_;
  std::thread thread_;
};

}  // namespace raycast::viewer
