#include "support/test_support.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "bvh/bvh_traverse_kernel.h"
#include "raycast/image_read.h"

extern char** environ;

namespace raycast::testing {

Eigen::Vector3d float_point(const Eigen::Vector3d& x) {
  // Through a volatile float: GCC 12's SLP vectoriser folds paired double -> float ->
  // double round trips away (x.cast<float>().cast<double>() leaves x and y unrounded).
  Eigen::Vector3d rounded;
  for (int k = 0; k < 3; ++k) {
    volatile float f = static_cast<float>(x[k]);
    rounded[k] = f;
  }
  return rounded;
}

Mesh with_float_corners(Mesh mesh) {
  for (Eigen::Vector3d& vertex : mesh.vertices) vertex = float_point(vertex);
  return mesh;
}

FloatCornersWheneverExact::FloatCornersWheneverExact() { detail::set_float_corners(detail::FloatCorners::whenever_exact); }
FloatCornersWheneverExact::~FloatCornersWheneverExact() { detail::set_float_corners(detail::FloatCorners::big_trees); }

bool same_hit(const std::optional<Hit>& x, const std::optional<Hit>& y) {
  const auto bits = [](double v) { return std::bit_cast<std::uint64_t>(v); };
  if (x.has_value() != y.has_value()) return false;
  if (!x) return true;
  bool same = x->object == y->object && x->triangle == y->triangle && bits(x->t) == bits(y->t);
  for (int axis = 0; axis < 3; ++axis) same = same && bits(x->normal[axis]) == bits(y->normal[axis]);
  return same;
}

std::size_t reference_stride() {
  static const std::size_t stride = [] {
    const char* text = std::getenv("RAYCAST_TEST_REFERENCE_STRIDE");
    if (text == nullptr || *text == '\0') return std::size_t{1};
    char* end = nullptr;
    const long value = std::strtol(text, &end, 10);
    if (*end != '\0' || value < 1 || value > 1000) {
      std::fprintf(stderr, "RAYCAST_TEST_REFERENCE_STRIDE: expected a whole number from 1 to 1000, got '%s'\n", text);
      std::exit(2);
    }
    if (value > 1) std::fprintf(stderr, "(the exhaustive reference on one ray in %ld)\n", value);
    return static_cast<std::size_t>(value);
  }();
  return stride;
}

namespace fs = std::filesystem;

std::optional<fs::path> seed_scenes_folder() {
  // RAYCAST_SHARED_DIR in the environment overrides the build's guess (../shared).
  const char* shared = std::getenv("RAYCAST_SHARED_DIR");
  const fs::path folder = fs::path(shared != nullptr ? shared : RAYCAST_SHARED_DIR) / "seed-scenes";
  if (fs::is_directory(folder / "data") && fs::is_directory(folder / "expected")) return folder;
  return std::nullopt;
}

Image read_png(const fs::path& path) { return load_png(path); }

namespace {
std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}
}  // namespace

CommandResult run_raycast(const std::vector<std::string>& arguments) {
  TemporaryFolder capture;
  const fs::path out_path = capture.path() / "stdout", err_path = capture.path() / "stderr";

  std::vector<std::string> words{RAYCAST_CLI};
  words.insert(words.end(), arguments.begin(), arguments.end());
  std::vector<char*> argv;
  for (auto& word : words) argv.push_back(word.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) throw std::runtime_error("cannot run " + words[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  // A crash shows as 128 + signal, like a shell, so tests can tell it from an exit code.
  const int exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return {exit_code, read_text(out_path), read_text(err_path)};
}

TemporaryFolder::TemporaryFolder() {
  std::random_device seed;
  path_ = fs::temp_directory_path() / ("raycast-test-" + std::to_string(::getpid()) + "-" + std::to_string(seed()));
  fs::create_directories(path_);
}

TemporaryFolder::~TemporaryFolder() {
  std::error_code ignored;
  fs::permissions(path_, fs::perms::owner_all, fs::perm_options::add, ignored);
  fs::remove_all(path_, ignored);
}

fs::path TemporaryFolder::write(const std::string& name, const std::string& text) const {
  const fs::path file = path_ / name;
  fs::create_directories(file.parent_path());
  std::ofstream(file, std::ios::binary) << text;
  return file;
}

std::vector<std::string> list_files(const fs::path& folder) {
  std::vector<std::string> files;
  if (!fs::exists(folder)) return files;
  for (const auto& entry : fs::recursive_directory_iterator(folder))
    if (!entry.is_directory()) files.push_back(fs::relative(entry.path(), folder).string());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace raycast::testing
