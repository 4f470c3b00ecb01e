#include "scene_watch.h"

#include <chrono>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "raycast/error.h"
#include "raycast/orbit.h"
#include "raycast/scene_io.h"

namespace raycast::viewer {

namespace {

namespace fs = std::filesystem;

// Short enough that a saved edit shows within a second, long enough to cost nothing.
constexpr auto poll_interval = std::chrono::milliseconds(200);

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// The mesh files a scene text names (objects[k].stl or .mesh, relative to the scene's folder);
// the ones load_scene reads. Text that does not parse names none: only the scene is watched.
std::vector<fs::path> mesh_paths(const std::string& text, const fs::path& folder) {
  std::vector<fs::path> paths;
  const nlohmann::json scene = nlohmann::json::parse(text, nullptr, false);
  if (!scene.is_object() || !scene.contains("objects") || !scene["objects"].is_array()) return paths;
  for (const nlohmann::json& object : scene["objects"]) {
    if (!object.is_object()) continue;
    for (const char* key : {"stl", "mesh"})
      if (object.contains(key) && object[key].is_string())
        paths.push_back(folder / object[key].get<std::string>());
  }
  return paths;
}

}  // namespace

SceneWatch::SceneWatch(fs::path path, const LoadLimits& limits) : path_(std::move(path)), limits_(limits) {
  // The files are stamped before they are read: an edit made during the load, or before the
  // watching thread first runs, then shows as a change (at worst one reload too many).
  std::vector<FileStamp> stamps = stamp_files();
  status_.scene = load(1);
  thread_ = std::thread([this, stamps = std::move(stamps)]() mutable { watch(std::move(stamps)); });
}

SceneWatch::~SceneWatch() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  stop_signal_.notify_all();
  thread_.join();
}

SceneStatus SceneWatch::status() const {
  std::lock_guard lock(mutex_);
  return status_;
}

std::shared_ptr<const LoadedScene> SceneWatch::load(std::uint64_t version) const {
  auto loaded = std::make_shared<LoadedScene>();
  loaded->scene = load_scene(path_, limits_);
  loaded->text = read_text(path_);
  loaded->bvh = build_scene_bvh(loaded->scene);
  loaded->pivot = default_orbit_centre(loaded->scene, loaded->scene.camera);
  loaded->version = version;
  return loaded;
}

std::vector<SceneWatch::FileStamp> SceneWatch::stamp_files() const {
  std::vector<fs::path> paths{path_};
  std::error_code error;
  if (fs::is_regular_file(path_, error)) {
    const std::vector<fs::path> meshes = mesh_paths(read_text(path_), path_.parent_path());
    paths.insert(paths.end(), meshes.begin(), meshes.end());
  }
  std::vector<FileStamp> stamps;
  for (const fs::path& path : paths) {
    FileStamp stamp{path};
    stamp.time = fs::last_write_time(path, error);
    stamp.exists = !error;
    if (stamp.exists) stamp.size = fs::file_size(path, error);
    if (error) stamp.size = 0;
    stamps.push_back(stamp);
  }
  return stamps;
}

void SceneWatch::watch(std::vector<FileStamp> seen) {
  std::unique_lock lock(mutex_);
  while (!stop_signal_.wait_for(lock, poll_interval, [this] { return stopping_; })) {
    lock.unlock();
    std::vector<FileStamp> now = stamp_files();
    if (now == seen) {
      lock.lock();
      continue;
    }
    seen = std::move(now);
    std::shared_ptr<const LoadedScene> loaded;
    std::string error;
    try {
      loaded = load(status().scene->version + 1);
    } catch (const InputError& failure) {
      error = std::string("raycast: ") + failure.what();
    } catch (const std::bad_alloc&) {
      error = "raycast: out of memory";
    }
    lock.lock();
    if (loaded) status_.scene = std::move(loaded);
    status_.error = error;
    ++status_.attempts;
  }
}

}  // namespace raycast::viewer
