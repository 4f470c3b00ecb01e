// raycast_bench: the fast path against Embree 3 and the exhaustive loop on generated
// scenes (and any scene files given), at 1920x1080 by default. Prints a table and
// writes the same figures as JSON. A benchmark, not a test: it asserts nothing.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <malloc.h>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include "embree_backend.h"
#include "raycast/bvh.h"
#include "raycast/mesh_gen.h"
#include "raycast/render.h"
#include "raycast/scene_io.h"

namespace {

using Clock = std::chrono::steady_clock;
using Eigen::Vector3d;
using raycast::bench::EmbreeMode;

double milliseconds_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// Resets the kernel's peak-resident counter (VmHWM) so each backend is measured
// alone, after handing memory freed by the previous one back to the system.
void reset_peak_memory() {
  malloc_trim(0);
  std::ofstream clear("/proc/self/clear_refs");
  clear << "5";
}

// Peak resident memory since the last reset, in bytes.
double peak_memory_bytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) * 1024;
  return 0;
}

// The median of some timings.
double median(std::vector<double> times) {
  std::sort(times.begin(), times.end());
  return times[times.size() / 2];
}

// The median of n timed runs of f.
double median_ms(int n, const std::function<void()>& f) {
  std::vector<double> times;
  for (int k = 0; k < n; ++k) {
    const auto start = Clock::now();
    f();
    times.push_back(milliseconds_since(start));
  }
  return median(times);
}

// Median render times of several backends measured side by side: one untimed
// warm-up render each, then `rounds` rounds in which every backend renders once,
// so that the machine's drifts (frequency, other load) fall on all of them alike.
std::vector<double> interleaved_medians_ms(int rounds, const std::vector<std::function<void()>>& renders) {
  for (const auto& render : renders) render();
  std::vector<std::vector<double>> times(renders.size());
  for (int round = 0; round < rounds; ++round)
    for (std::size_t k = 0; k < renders.size(); ++k) {
      const auto start = Clock::now();
      renders[k]();
      times[k].push_back(milliseconds_since(start));
    }
  std::vector<double> medians;
  for (const auto& backend : times) medians.push_back(median(backend));
  return medians;
}

struct BenchScene {
  std::string name;
  std::function<raycast::Scene()> make;
};

raycast::Scene knot_scene(int along, int around, bool room) {
  raycast::Scene scene;
  scene.camera = raycast::make_camera({0.3, -0.6, 3.0}, {-0.1, 0.2, -1}, {0, 1, 0}, 1, 1.6, 0.9);
  scene.objects.push_back(raycast::make_torus_knot(2, 3, 1, 0.3, along, around));
  if (room) {  // five walls of a room around the knot
    scene.objects.push_back(raycast::Plane{{0, 0, -1.5}, {0, 0, 1}});
    scene.objects.push_back(raycast::Plane{{-2.5, 0, 0}, {1, 0, 0}});
    scene.objects.push_back(raycast::Plane{{2.5, 0, 0}, {-1, 0, 0}});
    scene.objects.push_back(raycast::Plane{{0, -2, 0}, {0, 1, 0}});
    scene.objects.push_back(raycast::Plane{{0, 2, 0}, {0, -1, 0}});
  } else {
    scene.objects.push_back(raycast::Plane{{0, 0, -1.5}, {0, 0, 1}});
    scene.objects.push_back(raycast::Sphere{{1.2, 0.9, 0.2}, 0.35});
  }
  return scene;
}

std::vector<BenchScene> generated_scenes() {
  return {
      {"closed 1k + 5 planes", [] { return knot_scene(50, 10, true); }},
      {"closed 20k", [] { return knot_scene(500, 20, false); }},
      {"closed 330k", [] { return knot_scene(2750, 60, false); }},
      {"closed 5M", [] { return knot_scene(25000, 100, false); }},
      {"height field 2M",
       [] {
         raycast::Scene scene;
         scene.camera = raycast::make_camera({0, -2.2, 1.4}, {0, 2.2, -1.4}, {0, 0, 1}, 1, 1.6, 0.9);
         scene.objects.push_back(raycast::make_height_field(1000, 3));
         return scene;
       }},
      {"soup 200k",
       [] {
         raycast::Scene scene;
         scene.camera = raycast::make_camera({0.5, 0.5, 2.6}, {0, 0, -1}, {0, 1, 0}, 1, 1.6, 0.9);
         scene.objects.push_back(raycast::make_random_soup(200000, 4));
         return scene;
       }},
  };
}

// Pixels whose id colour differs between two renders.
long long differing_pixels(const raycast::Image& a, const raycast::Image& b) {
  long long count = 0;
  for (std::size_t k = 0; k + 2 < a.pixels.size(); k += 3)
    if (a.pixels[k] != b.pixels[k] || a.pixels[k + 1] != b.pixels[k + 1] || a.pixels[k + 2] != b.pixels[k + 2])
      ++count;
  return count;
}

std::string fixed(double value, int digits) {
  std::ostringstream out;
  out.setf(std::ios::fixed);
  out.precision(digits);
  out << value;
  return out.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"raycast_bench: raycast's BVH against Embree 3 and the exhaustive loop"};
  int width = 1920, height = 1080, repeat = 5, threads = 2;
  long long exhaustive_max_triangles = 20000;
  bool embree = true;
  std::string json_path = "raycast_bench.json";
  std::vector<std::string> only, files;
  app.add_option("-W,--width", width)->capture_default_str();
  app.add_option("-H,--height", height)->capture_default_str();
  app.add_option("--repeat", repeat, "Renders per measurement (median)")->capture_default_str();
  app.add_option("--threads", threads)->capture_default_str();
  app.add_option("--json", json_path)->capture_default_str();
  app.add_option("--only", only, "Run only generated scenes whose name contains one of these");
  app.add_option("--exhaustive-max-triangles", exhaustive_max_triangles)->capture_default_str();
  app.add_flag("!--no-embree", embree, "Skip the Embree columns");
  app.add_option("scenes", files, "Scene files to add");
  CLI11_PARSE(app, argc, argv);

  tbb::global_control thread_limit(tbb::global_control::max_allowed_parallelism, threads);
  std::vector<BenchScene> scenes;
  for (BenchScene& scene : generated_scenes()) {
    const bool wanted = only.empty() || std::any_of(only.begin(), only.end(), [&](const std::string& part) {
                          return scene.name.find(part) != std::string::npos;
                        });
    if (wanted) scenes.push_back(std::move(scene));
  }
  for (const std::string& file : files) scenes.push_back({file, [file] { return raycast::load_scene(file); }});

  raycast::RenderOptions options;
  options.width = width;
  options.height = height;
  const double rays = static_cast<double>(width) * height;
  auto mrays = [&](double ms) { return rays / (ms * 1e3); };

  nlohmann::ordered_json results = nlohmann::ordered_json::array();
  std::printf("%d x %d, %d threads, median of %d renders; ratio = raycast Mrays/s / Embree best Mrays/s\n\n", width,
              height, threads, repeat);
  std::printf("| scene | triangles | build ms | Embree build ms | render ms | Mrays/s | Embree 1 Mrays/s | Embree 16 Mrays/s | ratio | exhaustive Mrays/s | peak MB | Embree peak MB | accel B/tri | Embree B/tri | Embree id px off |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const BenchScene& bench_scene : scenes) {
    const raycast::Scene scene = bench_scene.make();
    const double triangles = static_cast<double>(raycast::count_triangles(scene));
    nlohmann::ordered_json row = {{"scene", bench_scene.name}, {"triangles", triangles}};

    // raycast alone: its build time and peak memory (the build and one render).
    reset_peak_memory();
    auto start = Clock::now();
    raycast::SceneBvh bvh = raycast::build_scene_bvh(scene);
    const double build_ms = milliseconds_since(start);
    raycast::Images ours = raycast::render(scene, bvh, options);
    const double peak = peak_memory_bytes();
    const double accel_bytes = static_cast<double>(raycast::bvh_memory_bytes(bvh));
    row["build_ms"] = build_ms;
    row["peak_bytes"] = peak;
    row["accel_bytes_per_triangle"] = triangles > 0 ? accel_bytes / triangles : 0;

    const auto render_ours = [&] { ours = raycast::render(scene, bvh, options); };
    double render_ms = 0, embree_build_ms = 0, single_ms = 0, packet_ms = 0, embree_peak = 0, embree_bytes = 0;
    long long id_off = 0;
    if (embree) {
      // Embree alone, likewise (raycast's tree set aside meanwhile and rebuilt after).
      bvh = {};
      reset_peak_memory();
      start = Clock::now();
      auto e = raycast::bench::build_embree_scene(scene, threads);
      embree_build_ms = milliseconds_since(start);
      raycast::Images theirs = raycast::bench::render_embree(scene, *e, options, EmbreeMode::single);
      theirs = {};  // one set of images at a time, as for raycast
      theirs = raycast::bench::render_embree(scene, *e, options, EmbreeMode::packet16);
      embree_peak = peak_memory_bytes();
      embree_bytes = static_cast<double>(raycast::bench::embree_memory_bytes(*e));
      bvh = raycast::build_scene_bvh(scene);
      // Then the render times side by side.
      const auto medians = interleaved_medians_ms(
          repeat, {render_ours,
                   [&] { theirs = raycast::bench::render_embree(scene, *e, options, EmbreeMode::single); },
                   [&] { theirs = raycast::bench::render_embree(scene, *e, options, EmbreeMode::packet16); }});
      render_ms = medians[0], single_ms = medians[1], packet_ms = medians[2];
      id_off = differing_pixels(ours.id, theirs.id);
      row["embree_build_ms"] = embree_build_ms;
      row["embree_single_render_ms"] = single_ms;
      row["embree_packet16_render_ms"] = packet_ms;
      row["embree_best_mrays_per_s"] = mrays(std::min(single_ms, packet_ms));
      row["ratio_to_embree"] = mrays(render_ms) / mrays(std::min(single_ms, packet_ms));
      row["embree_peak_bytes"] = embree_peak;
      row["embree_bytes_per_triangle"] = triangles > 0 ? embree_bytes / triangles : 0;
      row["embree_id_pixels_differing_from_exact"] = id_off;
    } else {
      render_ms = interleaved_medians_ms(repeat, {render_ours})[0];
    }
    bvh = {};
    row["render_ms"] = render_ms;
    row["mrays_per_s"] = mrays(render_ms);

    // The exhaustive loop, on small scenes only, at a quarter of the size (rays/s does not depend on it).
    double exhaustive_mrays = 0;
    if (triangles <= exhaustive_max_triangles) {
      raycast::RenderOptions small = options;
      small.width = std::max(1, width / 4);
      small.height = std::max(1, height / 4);
      small.accelerator = raycast::Accelerator::exhaustive;
      const double ms = median_ms(1, [&] { raycast::render(scene, small); });
      exhaustive_mrays = static_cast<double>(small.width) * small.height / (ms * 1e3);
      row["exhaustive_mrays_per_s"] = exhaustive_mrays;
    }
    results.push_back(row);

    const double best = embree ? mrays(std::min(single_ms, packet_ms)) : 0;
    std::printf("| %s | %.0f | %.1f | %s | %.1f | %.2f | %s | %s | %s | %s | %.0f | %s | %.1f | %s | %s |\n",
                bench_scene.name.c_str(), triangles, build_ms, embree ? fixed(embree_build_ms, 1).c_str() : "-",
                render_ms, mrays(render_ms), embree ? fixed(mrays(single_ms), 2).c_str() : "-",
                embree ? fixed(mrays(packet_ms), 2).c_str() : "-",
                embree ? fixed(mrays(render_ms) / best, 2).c_str() : "-",
                exhaustive_mrays > 0 ? fixed(exhaustive_mrays, 3).c_str() : "-", peak / 1e6,
                embree ? fixed(embree_peak / 1e6, 0).c_str() : "-", triangles > 0 ? accel_bytes / triangles : 0.0,
                embree && triangles > 0 ? fixed(embree_bytes / triangles, 1).c_str() : "-",
                embree ? std::to_string(id_off).c_str() : "-");
    std::fflush(stdout);
  }
  std::ofstream(json_path) << results.dump(2) << '\n';
  return 0;
}
