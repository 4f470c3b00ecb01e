// The `raycast` command: a thin layer over the library. It parses the command line,
// calls the library, and turns errors into one line on stderr and an exit code:
// 0 success, 1 bad scene, mesh or output, 2 bad command line.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "raycast/bvh.h"
#include "raycast/error.h"
#include "raycast/image_io.h"
#include "raycast/render.h"
#include "raycast/scene_io.h"
#include "raycast/version.h"
#include "viewer/view.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr int exit_bad_input = 1;
constexpr int exit_bad_command_line = 2;

// Everything `raycast render` is told.
struct RenderParams {
  std::string scene;  // empty: the default scene
  std::string output = ".";
  int width = 640;
  int height = 360;
  std::string format = "png";
  std::vector<std::string> passes{"id", "depth", "normal"};
  bool stats = false;
  int threads = 0;  // 0: every core
  std::string accelerator = "bvh";
  int repeat = 1;  // renders; the reported render_ms is their median
  long long max_pixels = raycast::default_max_pixels;
  long long max_triangles = raycast::LoadLimits{}.max_triangles;
  long long max_mesh_bytes = raycast::LoadLimits{}.max_mesh_bytes;
};

// A bad value on the command line: exit 2.
struct CommandLineError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The default scene ships next to the binary (build tree) or in share/raycast (install).
fs::path default_scene_path() {
  std::error_code error;
  const fs::path binary_folder = fs::read_symlink("/proc/self/exe", error).parent_path();
  for (const fs::path& candidate : {binary_folder / "scenes" / "default.json",
                                    binary_folder / ".." / "share" / "raycast" / "scenes" / "default.json"})
    if (fs::exists(candidate, error)) return candidate;
  throw raycast::InputError("default scene", "", "not found next to the raycast binary; give a scene file");
}

double milliseconds_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

int run_render(const RenderParams& params) {
  // Command-line values first: nothing is read or written when they are wrong.
  const long long pixels = static_cast<long long>(params.width) * params.height;
  if (pixels > params.max_pixels)
    throw CommandLineError("-W/-H: " + std::to_string(params.width) + "x" + std::to_string(params.height) +
                           " = " + std::to_string(pixels) + " pixels exceeds the limit of " +
                           std::to_string(params.max_pixels) + " pixels (raise it with --max-pixels)");
  raycast::RenderOptions options;
  options.width = params.width;
  options.height = params.height;
  options.passes = {false, false, false};
  for (const std::string& pass : params.passes) {
    if (pass == "id") options.passes.id = true;
    if (pass == "depth") options.passes.depth = true;
    if (pass == "normal") options.passes.normal = true;
  }
  const auto format = params.format == "ppm" ? raycast::ImageFormat::ppm : raycast::ImageFormat::png;
  const int threads = params.threads > 0 ? params.threads : tbb::this_task_arena::max_concurrency();
  tbb::global_control thread_limit(tbb::global_control::max_allowed_parallelism, threads);

  const fs::path scene_path = params.scene.empty() ? default_scene_path() : fs::path(params.scene);
  const auto load_start = Clock::now();
  raycast::LoadLimits limits;
  limits.max_triangles = params.max_triangles;
  limits.max_mesh_bytes = params.max_mesh_bytes;
  const raycast::Scene scene = raycast::load_scene(scene_path, limits);
  const double load_ms = milliseconds_since(load_start);

  const fs::path folder = params.output;
  std::error_code error;
  fs::create_directories(folder, error);
  if (error || !fs::is_directory(folder))
    throw raycast::InputError(folder.string(), "", "cannot create the output folder" +
                                                       (error ? " (" + error.message() + ")" : std::string(" (a file is in the way)")));

  // The BVH is built once; each repeat renders again and the median time is reported.
  options.accelerator = params.accelerator == "exhaustive" ? raycast::Accelerator::exhaustive
                                                           : raycast::Accelerator::bvh;
  raycast::Images images;
  double build_ms = 0;
  std::vector<double> render_times;
  std::optional<raycast::SceneBvh> bvh;
  if (options.accelerator == raycast::Accelerator::bvh) {
    const auto build_start = Clock::now();
    bvh = raycast::build_scene_bvh(scene);
    build_ms = milliseconds_since(build_start);
  }
  for (int k = 0; k < params.repeat; ++k) {
    const auto render_start = Clock::now();
    images = bvh ? raycast::render(scene, *bvh, options) : raycast::render(scene, options);
    render_times.push_back(milliseconds_since(render_start));
  }
  std::sort(render_times.begin(), render_times.end());
  const double render_ms = render_times[render_times.size() / 2];

  const std::string extension = "." + params.format;
  std::vector<raycast::ImageFile> files;
  if (options.passes.id) files.push_back({folder / ("id" + extension), &images.id});
  if (options.passes.depth) files.push_back({folder / ("depth" + extension), &images.depth});
  if (options.passes.normal) files.push_back({folder / ("normal" + extension), &images.normal});
  raycast::write_images_atomically(files, format);

  if (params.stats) {
    const nlohmann::ordered_json stats = {
        {"scene", scene_path.string()},
        {"width", params.width},
        {"height", params.height},
        {"objects", scene.objects.size()},
        {"triangles", raycast::count_triangles(scene)},
        {"load_ms", load_ms},
        {"build_ms", build_ms},
        {"render_ms", render_ms},
        {"mrays_per_s", render_ms > 0 ? pixels / (render_ms * 1e3) : 0.0},
        {"threads", threads},
        {"accelerator", params.accelerator},
        {"repeat", params.repeat},
    };
    std::cout << stats.dump() << std::endl;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"raycast: casts one viewing ray per pixel into spheres, planes, triangles and "
               "triangle meshes, and writes id, depth and normal images."};
  app.set_version_flag("--version", std::string("raycast ") + raycast::version);
  app.require_subcommand(1);

  RenderParams params;
  CLI::App* render = app.add_subcommand("render", "Render a scene's id, depth and normal images.");
  render->add_option("scene", params.scene, "Scene JSON file (default: the project's default scene)");
  render->add_option("-o,--output", params.output, "Output folder, created if missing")->capture_default_str();
  render->add_option("-W,--width", params.width, "Image width in pixels")
      ->check(CLI::PositiveNumber)->capture_default_str();
  render->add_option("-H,--height", params.height, "Image height in pixels")
      ->check(CLI::PositiveNumber)->capture_default_str();
  render->add_option("--format", params.format, "Image format")
      ->check(CLI::IsMember({"png", "ppm"}))->capture_default_str();
  render->add_option("--passes", params.passes, "Images to write, comma-separated")
      ->delimiter(',')->check(CLI::IsMember({"id", "depth", "normal"}))->capture_default_str();
  render->add_flag("--stats", params.stats, "Print one JSON line of statistics to stdout");
  render->add_option("--threads", params.threads, "Worker threads (default: every core)")
      ->check(CLI::PositiveNumber);
  render->add_option("--accelerator", params.accelerator,
                     "First-hit search: bvh (fast) or exhaustive (reference); same images")
      ->check(CLI::IsMember({"bvh", "exhaustive"}))->capture_default_str();
  render->add_option("--repeat", params.repeat, "Render this many times; --stats reports the median")
      ->check(CLI::PositiveNumber)->capture_default_str();
  render->add_option("--max-pixels", params.max_pixels, "Refuse images with more pixels than this")
      ->check(CLI::PositiveNumber)->capture_default_str();
  render->add_option("--max-triangles", params.max_triangles, "Refuse meshes with more triangles than this")
      ->check(CLI::PositiveNumber)->capture_default_str();
  render->add_option("--max-mesh-bytes", params.max_mesh_bytes, "Refuse mesh files larger than this")
      ->check(CLI::PositiveNumber)->capture_default_str();

  raycast::viewer::ViewParams view_params;
  CLI::App* view = raycast::viewer::add_view_command(app, view_params);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& help) {
    return app.exit(help);
  } catch (const CLI::CallForAllHelp& help) {
    return app.exit(help);
  } catch (const CLI::CallForVersion& version) {
    return app.exit(version);
  } catch (const CLI::ParseError& error) {
    std::cerr << "raycast: " << error.what() << " (see raycast --help)\n";
    return exit_bad_command_line;
  }

  try {
    if (view->parsed()) {
      if (view_params.scene.empty()) view_params.scene = default_scene_path();
      return raycast::viewer::run_view(view_params);
    }
    return run_render(params);
  } catch (const CommandLineError& error) {
    std::cerr << "raycast: " << error.what() << '\n';
    return exit_bad_command_line;
  } catch (const raycast::InputError& error) {
    std::cerr << "raycast: " << error.what() << '\n';
    return exit_bad_input;
  } catch (const std::bad_alloc&) {
    std::cerr << "raycast: out of memory\n";
    return exit_bad_input;
  }
}
