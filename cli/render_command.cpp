#include "render_command.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include "camera_options.h"
#include "parse.h"
#include "progress.h"
#include "raycast/atomic_write.h"
#include "raycast/bvh.h"
#include "raycast/error.h"
#include "raycast/hit_data_io.h"
#include "raycast/render.h"
#include "raycast/scene_io.h"
#include "raycast/view_files.h"

namespace raycast::cli {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const std::vector<std::string> image_passes{"id", "depth", "normal"};

// Everything `raycast render` is told, as given.
struct RenderParams {
  std::string scene;  // empty: the default scene
  std::string output = ".";
  std::string width = "640";
  std::string height = "360";
  std::string format = "png";
  std::vector<std::string> passes;  // empty: every pass of the format
  bool stats = false;
  std::string threads;  // empty: every core
  std::string accelerator = "bvh";
  std::string repeat = "1";
  std::string max_pixels = std::to_string(default_max_pixels);
  std::string max_triangles = std::to_string(LoadLimits{}.max_triangles);
  std::string max_mesh_bytes = std::to_string(LoadLimits{}.max_mesh_bytes);
  bool progress = false;
  bool quiet = false;
  CameraOptions camera;
};

double milliseconds_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Folders made for an orbit's views, removed again (when still empty) unless kept.
class CreatedFolders {
 public:
  void create(const fs::path& folder) {
    if (!fs::exists(folder)) created_.push_back(folder);
    create_output_folder(folder);
  }
  void keep() { created_.clear(); }
  ~CreatedFolders() {
    std::error_code ignored;
    for (auto folder = created_.rbegin(); folder != created_.rend(); ++folder) fs::remove(*folder, ignored);
  }

 private:
  std::vector<fs::path> created_;
};

int run_render(const RenderParams& params) {
  // Command-line values first: nothing is read or written when they are wrong.
  const int width = static_cast<int>(parse_positive_whole("--width", params.width, 1 << 30));
  const int height = static_cast<int>(parse_positive_whole("--height", params.height, 1 << 30));
  const long long max_pixels = parse_positive_whole("--max-pixels", params.max_pixels);
  const long long pixels = static_cast<long long>(width) * height;
  if (pixels > max_pixels)
    throw CommandLineError("-W/-H: " + std::to_string(width) + "x" + std::to_string(height) + " = " +
                           std::to_string(pixels) + " pixels exceeds the limit of " + std::to_string(max_pixels) +
                           " pixels (raise it with --max-pixels)");
  check_names("--format", {params.format}, {"png", "ppm", "npy", "exr"});
  check_names("--accelerator", {params.accelerator}, {"bvh", "exhaustive"});
  const bool images_wanted = params.format == "png" || params.format == "ppm";
  const std::vector<std::string> passes = params.passes.empty() ? (images_wanted ? image_passes : hit_pass_names()) : params.passes;
  check_names("--passes", passes, images_wanted ? image_passes : hit_pass_names());
  const int threads = params.threads.empty() ? tbb::this_task_arena::max_concurrency()
                                             : static_cast<int>(parse_positive_whole("--threads", params.threads, 4096));
  const int repeat = static_cast<int>(parse_positive_whole("--repeat", params.repeat, 1'000'000));
  LoadLimits limits;
  limits.max_triangles = parse_positive_whole("--max-triangles", params.max_triangles);
  limits.max_mesh_bytes = parse_positive_whole("--max-mesh-bytes", params.max_mesh_bytes);
  const CameraOverrides overrides = parse_camera_options(params.camera);

  // The files of a view are the library's (view_files.h), as the batch tool writes them.
  const ViewSettings settings = make_view_settings(width, height, view_format(params.format), passes);
  const bool use_bvh = params.accelerator == "bvh";
  tbb::global_control thread_limit(tbb::global_control::max_allowed_parallelism, threads);

  const fs::path scene_path = params.scene.empty() ? default_scene_path() : fs::path(params.scene);
  const auto load_start = Clock::now();
  Scene scene = load_scene(scene_path, limits);
  const double load_ms = milliseconds_since(load_start);
  const Camera camera = apply_camera_overrides(scene.camera, overrides, width, height);
  const std::vector<Camera> views = views_of(scene, camera, overrides);

  const fs::path folder = params.output;
  create_output_folder(folder);

  // The BVH is built once for every view and repeat.
  double build_ms = 0;
  std::optional<SceneBvh> bvh;
  if (use_bvh) {
    const auto build_start = Clock::now();
    bvh = build_scene_bvh(scene);
    build_ms = milliseconds_since(build_start);
  }

  const ProgressMode mode = params.quiet ? ProgressMode::never : params.progress ? ProgressMode::always : ProgressMode::automatic;
  ProgressBar progress(mode, static_cast<std::uint64_t>(pixels) * views.size() * repeat);
  std::uint64_t rays_before = 0;  // rays of the views already rendered
  const RowsDone rows_done = [&](int rows) { progress.set_done(rays_before + static_cast<std::uint64_t>(rows) * width); };

  // Declared in this order so that on an error the temporaries go first, then the
  // folders made for them (empty by then).
  CreatedFolders view_folders;
  AtomicFileGroup files;
  std::vector<double> render_times;
  for (int round = 0; round < repeat; ++round) {
    double round_ms = 0;  // casting only: encoding and writing the files are not counted
    for (std::size_t k = 0; k < views.size(); ++k) {
      const Camera& view = views[k];
      const bool keep = round == repeat - 1;
      const fs::path view_path = views.size() > 1 || overrides.orbit > 0 ? folder / view_folder_name(k) : folder;
      if (keep) view_folders.create(view_path);
      const auto render_start = Clock::now();
      const ViewData data = compute_view(scene, bvh ? &*bvh : nullptr, view, settings, rows_done);
      round_ms += milliseconds_since(render_start);
      if (keep) add_view_files(files, view_path, data, settings);
      rays_before += static_cast<std::uint64_t>(pixels);
      progress.set_done(rays_before);
    }
    render_times.push_back(round_ms);
  }
  progress.finish();

  if (overrides.orbit > 0) {
    const std::string text = cameras_listing(scene_path.string(), views);
    files.add(folder / "cameras.json", std::vector<unsigned char>(text.begin(), text.end()));
  }
  files.commit();
  view_folders.keep();

  if (params.stats) {
    std::sort(render_times.begin(), render_times.end());
    const double render_ms = render_times[render_times.size() / 2];
    const double rays = static_cast<double>(pixels) * static_cast<double>(views.size());
    const nlohmann::ordered_json stats = {
        {"scene", scene_path.string()},
        {"width", width},
        {"height", height},
        {"views", views.size()},
        {"objects", scene.objects.size()},
        {"triangles", count_triangles(scene)},
        {"load_ms", load_ms},
        {"build_ms", build_ms},
        {"render_ms", render_ms},
        {"mrays_per_s", render_ms > 0 ? rays / (render_ms * 1e3) : 0.0},
        {"threads", threads},
        {"accelerator", params.accelerator},
        {"repeat", repeat},
    };
    std::cout << stats.dump() << std::endl;
  }
  return 0;
}

}  // namespace

Subcommand add_render_command(CLI::App& app) {
  auto params = std::make_shared<RenderParams>();
  CLI::App* render = app.add_subcommand("render", "Render a scene's images (id, depth, normal) or its float data.");
  render->add_option("scene", params->scene, "Scene JSON file (default: the project's default scene)");
  render->add_option("-o,--output", params->output, "Output folder, created if missing")->capture_default_str();
  render->add_option("-W,--width", params->width, "Image width in pixels")->capture_default_str();
  render->add_option("-H,--height", params->height, "Image height in pixels")->capture_default_str();
  render->add_option("--format", params->format,
                     "png or ppm (images), npy (one array per pass) or exr (one multi-channel file)")
      ->capture_default_str();
  render->add_option("--passes", params->passes,
                     "Comma-separated; png/ppm: id,depth,normal; npy/exr: t,distance,object,primitive,position,"
                     "normal_vector (default: all of the format)")
      ->delimiter(',');
  add_camera_options(*render, params->camera);
  render->add_flag("--stats", params->stats, "Print one JSON line of statistics to stdout");
  render->add_flag("--progress", params->progress, "Show the progress bar even when stderr is not a terminal");
  render->add_flag("--quiet", params->quiet, "Never show the progress bar");
  render->add_option("--threads", params->threads, "Worker threads (default: every core)");
  render->add_option("--accelerator", params->accelerator,
                     "First-hit search: bvh (fast) or exhaustive (reference); same results")
      ->capture_default_str();
  render->add_option("--repeat", params->repeat, "Render this many times; --stats reports the median")
      ->capture_default_str();
  render->add_option("--max-pixels", params->max_pixels, "Refuse images with more pixels than this")->capture_default_str();
  render->add_option("--max-triangles", params->max_triangles, "Refuse meshes with more triangles than this")
      ->capture_default_str();
  render->add_option("--max-mesh-bytes", params->max_mesh_bytes, "Refuse mesh files larger than this")
      ->capture_default_str();
  return {render, [params] { return run_render(*params); }};
}

}  // namespace raycast::cli
