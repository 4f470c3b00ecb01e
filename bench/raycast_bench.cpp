// raycast_bench: the fast path against Embree 3 (tuned as its documentation advises)
// and the exhaustive loop, on generated scenes (and any scene files given), at
// 1920x1080 by default: loading, building, peak memory, renders in every Embree mode,
// and 2 M arbitrary rays. Prints tables and writes the same figures as JSON. A
// benchmark, not a test: it asserts nothing.

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <unistd.h>
#include <nlohmann/json.hpp>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "bench_scenes.h"
#include "embree_backend.h"
#include "measure.h"
#include "raycast/bvh.h"
#include "raycast/ray_batch.h"
#include "raycast/render.h"
#include "raycast/scene_io.h"

namespace {

using namespace raycast::bench;

// Pixels whose colour differs between two images of the same size.
long long differing_pixels(const raycast::Image& a, const raycast::Image& b) {
  long long count = 0;
  const auto channels = static_cast<std::size_t>(a.channels);
  for (std::size_t k = 0; k + channels <= a.pixels.size(); k += channels)
    if (!std::equal(a.pixels.begin() + k, a.pixels.begin() + k + channels, b.pixels.begin() + k)) ++count;
  return count;
}

// raycast's single-ray walks over every ray, in parallel, into arrays: the batch form
// of intersect_scene_bvh, which keeps twelve walks interleaved, a finished one's place
// taken by the next ray (each ray still walks alone, with its own box and leaf tests).
void intersect_raycast(const raycast::SceneBvh& bvh, const RaySet& set, std::vector<int>& objects,
                       std::vector<double>& t) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, set.rays.size(), raycast::batch_grain),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      constexpr std::size_t chunk = 128;  // as cast_rays hands them over
                      const std::vector<double> min_t(chunk, 0.0);
                      std::vector<std::optional<raycast::PreliminaryHit>> hits(chunk);
                      for (std::size_t first = range.begin(); first < range.end(); first += chunk) {
                        const std::size_t n = std::min(chunk, range.end() - first);
                        raycast::intersect_scene_bvh(bvh, std::span(set.rays).subspan(first, n),
                                                     std::span(min_t).first(n), std::span(hits).first(n));
                        for (std::size_t r = 0; r < n; ++r) {
                          objects[first + r] = hits[r] ? hits[r]->object : -1;
                          t[first + r] = hits[r] ? hits[r]->t : 0;
                        }
                      }
                    });
}

long long disagreements(const std::vector<int>& a, const std::vector<int>& b) {
  long long count = 0;
  for (std::size_t k = 0; k < a.size(); ++k) count += a[k] != b[k];
  return count;
}

std::string fixed(double value, int digits) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", digits, value);
  return text;
}

struct Row {
  std::string scene;
  double triangles = 0;
  double load_ms = 0, build_ms = 0, peak = 0, accel_bytes = 0;
  double embree_load_ms = 0, embree_build_ms = 0, embree_medium_build_ms = 0, embree_peak = 0, embree_bytes = 0;
  double render_ms = 0, exhaustive_mrays = 0;
  std::vector<double> mode_ms;           // by Embree mode: the best of its variants
  std::vector<EmbreeTrace> mode_trace;   // that variant
  std::vector<long long> mode_id_off;    // its id pixels differing from raycast's exact image
  double rays_ms = 0, rays_single_ms = 0, rays_packet_ms = 0;
  long long rays_single_off = 0, rays_packet_off = 0;
};

// The variants of each mode tried on a scene: planes before and after Embree (when
// the scene has planes), and for coherent packets and streams 8x8 and 16x16 tiles.
std::vector<EmbreeTrace> variants(EmbreeMode mode, bool has_planes) {
  std::vector<EmbreeTrace> traces;
  const bool coherent = mode == EmbreeMode::packet16_coherent || mode == EmbreeMode::stream_coherent;
  for (const int tile : {8, 16}) {
    if (tile == 16 && !coherent) continue;
    for (const EmbreePlanes planes : {EmbreePlanes::before, EmbreePlanes::after})
      if (planes == EmbreePlanes::before || has_planes) traces.push_back({mode, tile, planes});
  }
  return traces;
}

bool has_planes(const raycast::Scene& scene) {
  return std::any_of(scene.objects.begin(), scene.objects.end(),
                     [](const raycast::Object& object) { return std::holds_alternative<raycast::Plane>(object); });
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"raycast_bench: raycast's BVH against Embree 3 and the exhaustive loop"};
  int width = 1920, height = 1080, repeat = 5, threads = 2;
  long long exhaustive_max_triangles = 1000;
  std::size_t ray_count = 2'000'000;
  bool embree = true, stream = true;
  std::string json_path = "raycast_bench.json", folder = "", spheres = "user";
  std::vector<std::string> only, files;
  EmbreeSettings settings;
  app.add_option("-W,--width", width)->capture_default_str();
  app.add_option("-H,--height", height)->capture_default_str();
  app.add_option("--repeat", repeat, "Rounds per measurement (median)")->capture_default_str();
  app.add_option("--threads", threads)->capture_default_str();
  app.add_option("--json", json_path)->capture_default_str();
  app.add_option("--only", only, "Run only generated scenes whose name contains one of these");
  app.add_option("--exhaustive-max-triangles", exhaustive_max_triangles)->capture_default_str();
  app.add_option("--rays", ray_count, "Arbitrary rays per scene (0: none)")->capture_default_str();
  app.add_option("--mesh-folder", folder, "Where the generated meshes are written as STL (default: a temporary folder)");
  app.add_flag("!--no-embree", embree, "Skip the Embree columns");
  app.add_option("--embree-spheres", spheres, "user (user geometry) or points (RTC_GEOMETRY_TYPE_SPHERE_POINT)")
      ->check(CLI::IsMember({"user", "points"}))
      ->capture_default_str();
  app.add_option("--embree-config", settings.device_config, "Extra rtcNewDevice settings, e.g. max_isa=avx2");
  app.add_flag("!--no-embree-stream", stream, "Skip Embree's rtcIntersect1M streams (coherent, one per tile)");
  app.add_option("scenes", files, "Scene files to add");
  CLI11_PARSE(app, argc, argv);
  settings.threads = threads;
  settings.spheres = spheres == "points" ? EmbreeSpheres::round_points : EmbreeSpheres::user_geometry;

  tbb::global_control thread_limit(tbb::global_control::max_allowed_parallelism, threads);
  std::vector<BenchScene> scenes;
  for (BenchScene& scene : generated_scenes()) {
    const bool wanted = only.empty() || std::any_of(only.begin(), only.end(), [&](const std::string& part) {
                          return scene.name.find(part) != std::string::npos;
                        });
    if (wanted) scenes.push_back(std::move(scene));
  }
  const std::filesystem::path mesh_folder =
      folder.empty() ? std::filesystem::temp_directory_path() / ("raycast_bench." + std::to_string(::getpid()))
                     : std::filesystem::path(folder);
  std::filesystem::create_directories(mesh_folder);

  std::vector<EmbreeMode> modes = {EmbreeMode::single, EmbreeMode::packet16_incoherent, EmbreeMode::packet16_coherent};
  if (stream) modes.push_back(EmbreeMode::stream_coherent);

  raycast::RenderOptions options;
  options.width = width;
  options.height = height;
  const double pixels = static_cast<double>(width) * height;
  const auto mrays = [&](double ms, double rays) { return rays / (ms * 1e3); };

  std::fprintf(stderr, "Embree: %s spheres, device \"threads=%d%s%s\"\n", spheres.c_str(), threads,
               settings.device_config.empty() ? "" : ",", settings.device_config.c_str());
  std::vector<Row> rows;
  nlohmann::ordered_json results = nlohmann::ordered_json::array();
  const auto measure = [&](const std::string& name, const PreparedScene& prepared, bool from_files,
                           const std::function<raycast::Scene()>& load) {
    Row row;
    row.scene = name;
    row.triangles = prepared.triangles;

    // raycast alone: load, build, one render; peak memory over all three.
    reset_peak_memory();
    raycast::Scene scene;
    row.load_ms = time_ms([&] { scene = load(); });
    raycast::SceneBvh bvh;
    row.build_ms = time_ms([&] { bvh = raycast::build_scene_bvh(scene); });
    raycast::Images ours = raycast::render(scene, bvh, options);
    row.peak = peak_memory_bytes();
    row.accel_bytes = static_cast<double>(raycast::bvh_memory_bytes(bvh));
    if (!embree) {
      row.render_ms = interleaved_medians_ms(repeat, {[&] { ours = raycast::render(scene, bvh, options); }})[0];
      rows.push_back(row);
      return;
    }

    // Embree alone, likewise (raycast's scene set aside meanwhile, loaded again after).
    const std::vector<std::filesystem::path> no_files;
    const auto& mesh_files = from_files ? prepared.mesh_files : no_files;
    const raycast::Scene& source = from_files ? prepared.skeleton : scene;
    if (from_files) scene = {}, bvh = {}, ours = {};
    reset_peak_memory();
    EmbreeScenePtr e;
    row.embree_load_ms = time_ms([&] { e = make_embree_scene(source, settings, mesh_files); });
    row.embree_build_ms = time_ms([&] { commit_embree_scene(*e); });
    raycast::Images theirs = render_embree(*e, source.camera, options, EmbreeTrace{});
    row.embree_peak = peak_memory_bytes();
    row.embree_bytes = static_cast<double>(embree_memory_bytes(*e));
    theirs = {};
    {
      EmbreeSettings medium = settings;
      medium.quality = RTC_BUILD_QUALITY_MEDIUM;
      EmbreeScenePtr m = make_embree_scene(source, medium, mesh_files);
      row.embree_medium_build_ms = time_ms([&] { commit_embree_scene(*m); });
    }
    if (from_files) {
      scene = load();
      bvh = raycast::build_scene_bvh(scene);
    }

    // The renders side by side: raycast, then every variant of every Embree mode.
    std::vector<std::function<void()>> runs = {[&] { ours = raycast::render(scene, bvh, options); }};
    std::vector<EmbreeTrace> traces;
    for (const EmbreeMode mode : modes)
      for (const EmbreeTrace& trace : variants(mode, has_planes(scene))) traces.push_back(trace);
    std::vector<raycast::Images> trace_images(traces.size());
    for (std::size_t v = 0; v < traces.size(); ++v)
      runs.push_back([&, v] { trace_images[v] = render_embree(*e, scene.camera, options, traces[v]); });
    const std::vector<double> medians = interleaved_medians_ms(repeat, runs);
    row.render_ms = medians[0];
    for (const EmbreeMode mode : modes) {
      std::size_t best = traces.size();
      for (std::size_t v = 0; v < traces.size(); ++v)
        if (traces[v].mode == mode && (best == traces.size() || medians[v + 1] < medians[best + 1])) best = v;
      row.mode_ms.push_back(medians[best + 1]);
      row.mode_trace.push_back(traces[best]);
      row.mode_id_off.push_back(differing_pixels(ours.id, trace_images[best].id));
    }
    trace_images = {};

    // Arbitrary rays side by side: raycast's single-ray walk, rtcIntersect1, rtcIntersect16.
    if (ray_count > 0) {
      const RaySet set = make_random_rays(scene, ray_count, 317);
      std::vector<int> our_objects(ray_count);
      std::vector<double> our_t(ray_count);
      std::vector<EmbreeTrace> ray_traces = variants(EmbreeMode::single, has_planes(scene));
      for (const EmbreeTrace& trace : variants(EmbreeMode::packet16_incoherent, has_planes(scene)))
        ray_traces.push_back(trace);
      std::vector<std::vector<int>> objects(ray_traces.size(), std::vector<int>(ray_count));
      std::vector<float> t(ray_count);
      std::vector<std::function<void()>> ray_runs = {[&] { intersect_raycast(bvh, set, our_objects, our_t); }};
      for (std::size_t v = 0; v < ray_traces.size(); ++v)
        ray_runs.push_back([&, v] { intersect_embree(*e, set, ray_traces[v], objects[v], t); });
      const std::vector<double> ray_medians = interleaved_medians_ms(repeat, ray_runs);
      row.rays_ms = ray_medians[0];
      row.rays_single_ms = row.rays_packet_ms = 1e300;
      for (std::size_t v = 0; v < ray_traces.size(); ++v) {
        const bool single = ray_traces[v].mode == EmbreeMode::single;
        double& best = single ? row.rays_single_ms : row.rays_packet_ms;
        if (ray_medians[v + 1] < best) {
          best = ray_medians[v + 1];
          (single ? row.rays_single_off : row.rays_packet_off) = disagreements(our_objects, objects[v]);
        }
      }
    }

    // The exhaustive loop, on small scenes only, at a quarter of the size (rays/s does not depend on it).
    if (row.triangles <= static_cast<double>(exhaustive_max_triangles)) {
      raycast::RenderOptions small = options;
      small.width = std::max(1, width / 4);
      small.height = std::max(1, height / 4);
      small.accelerator = raycast::Accelerator::exhaustive;
      const double ms = time_ms([&] { raycast::render(scene, small); });
      row.exhaustive_mrays = mrays(ms, static_cast<double>(small.width) * small.height);
    }
    rows.push_back(row);
    std::fprintf(stderr, "done: %s\n", name.c_str());
  };

  for (const BenchScene& bench_scene : scenes) {
    const PreparedScene prepared = prepare_scene(bench_scene.make(), bench_scene.name, mesh_folder);
    measure(bench_scene.name, prepared, true, [&] { return load_prepared_scene(prepared); });
    for (const auto& file : prepared.mesh_files)
      if (!file.empty()) std::filesystem::remove(file);
  }
  for (const std::string& file : files) {
    PreparedScene prepared;
    prepared.skeleton = raycast::load_scene(file);
    prepared.triangles = static_cast<double>(raycast::count_triangles(prepared.skeleton));
    measure(file, prepared, false, [&] { return raycast::load_scene(file); });
  }
  if (folder.empty()) std::filesystem::remove_all(mesh_folder);

  // Renders.
  std::printf("%d x %d, %d threads, medians of %d interleaved rounds after a warm-up; ratio = raycast Mrays/s / "
              "Embree's best mode\n\n",
              width, height, threads, repeat);
  std::printf("| scene | triangles | raycast Mrays/s |");
  for (const EmbreeMode mode : modes) std::printf(" Embree %s |", mode_name(mode));
  std::printf(" ratio | Embree best | its id px off | exhaustive Mrays/s |\n|---|---:|---:|");
  for (std::size_t m = 0; m < modes.size(); ++m) std::printf("---:|");
  std::printf("---:|---|---:|---:|\n");
  for (Row& row : rows) {
    nlohmann::ordered_json json = {{"scene", row.scene},          {"triangles", row.triangles},
                                   {"load_ms", row.load_ms},      {"build_ms", row.build_ms},
                                   {"peak_bytes", row.peak},      {"accel_bytes", row.accel_bytes},
                                   {"render_ms", row.render_ms},  {"mrays_per_s", mrays(row.render_ms, pixels)}};
    std::printf("| %s | %.0f | %.2f |", row.scene.c_str(), row.triangles, mrays(row.render_ms, pixels));
    std::size_t best = 0;
    for (std::size_t m = 0; m < row.mode_ms.size(); ++m) {
      std::printf(" %.2f |", mrays(row.mode_ms[m], pixels));
      json["embree"][mode_name(modes[m])] = {{"best_variant", trace_name(row.mode_trace[m])},
                                             {"render_ms", row.mode_ms[m]},
                                             {"mrays_per_s", mrays(row.mode_ms[m], pixels)},
                                             {"id_pixels_differing_from_exact", row.mode_id_off[m]}};
      if (row.mode_ms[m] < row.mode_ms[best]) best = m;
    }
    if (embree) {
      const double ratio = row.mode_ms[best] / row.render_ms;
      json["embree_best"] = trace_name(row.mode_trace[best]);
      json["ratio_to_embree_best"] = ratio;
      std::printf(" %.2f | %s | %lld |", ratio, trace_name(row.mode_trace[best]).c_str(), row.mode_id_off[best]);
    } else {
      std::printf(" - | - | - |");
    }
    std::printf(" %s |\n", row.exhaustive_mrays > 0 ? fixed(row.exhaustive_mrays, 3).c_str() : "-");
    if (row.exhaustive_mrays > 0) json["exhaustive_mrays_per_s"] = row.exhaustive_mrays;
    if (embree) {
      json["embree_load_ms"] = row.embree_load_ms;
      json["embree_build_ms_high"] = row.embree_build_ms;
      json["embree_build_ms_medium"] = row.embree_medium_build_ms;
      json["embree_peak_bytes"] = row.embree_peak;
      json["embree_bytes"] = row.embree_bytes;
    }
    if (embree && ray_count > 0)
      json["arbitrary_rays"] = {{"count", ray_count},
                                {"raycast_ms", row.rays_ms},
                                {"embree_single_ms", row.rays_single_ms},
                                {"embree_packet16_ms", row.rays_packet_ms},
                                {"embree_single_disagreements", row.rays_single_off},
                                {"embree_packet16_disagreements", row.rays_packet_off}};
    results.push_back(json);
  }

  // Loading, building and memory.
  std::printf("\nload = reading the scene's meshes from binary STL (raycast: load_mesh; Embree: a plain reader into "
              "its buffers); peak = resident memory over load, build and one render, each side alone\n\n");
  std::printf("| scene | triangles | load ms | Embree load ms | build ms | Embree HIGH build ms | Embree MEDIUM build ms "
              "| build / HIGH | peak MB | Embree peak MB | accel B/tri | Embree B/tri |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Row& row : rows) {
    const bool tris = row.triangles > 0;
    std::printf("| %s | %.0f | %.1f | %s | %.1f | %s | %s | %s | %.0f | %s | %s | %s |\n", row.scene.c_str(),
                row.triangles, row.load_ms, embree ? fixed(row.embree_load_ms, 1).c_str() : "-", row.build_ms,
                embree ? fixed(row.embree_build_ms, 1).c_str() : "-",
                embree ? fixed(row.embree_medium_build_ms, 1).c_str() : "-",
                embree && row.embree_build_ms > 0 ? fixed(row.build_ms / row.embree_build_ms, 2).c_str() : "-",
                row.peak / 1e6, embree ? fixed(row.embree_peak / 1e6, 0).c_str() : "-",
                tris ? fixed(row.accel_bytes / row.triangles, 1).c_str() : "-",
                embree && tris ? fixed(row.embree_bytes / row.triangles, 1).c_str() : "-");
  }

  // Arbitrary rays.
  if (embree && ray_count > 0) {
    std::printf("\n%zu arbitrary rays per scene (origins uniform in the box of the scene's objects, directions uniform "
                "on the sphere, seed 317, t >= 0): raycast's intersect_scene_bvh (batch form: twelve walks interleaved on trees above 2 MiB) against Embree, incoherent context; "
                "ratio = raycast Mrays/s / Embree's best; off = rays whose first object differs from raycast's\n\n",
                ray_count);
    std::printf("| scene | raycast Mrays/s | Embree rtcIntersect1 Mrays/s | Embree rtcIntersect16 Mrays/s | ratio | "
                "rtcIntersect1 off | rtcIntersect16 off |\n|---|---:|---:|---:|---:|---:|---:|\n");
    for (const Row& row : rows) {
      const double n = static_cast<double>(ray_count);
      std::printf("| %s | %.2f | %.2f | %.2f | %.2f | %lld | %lld |\n", row.scene.c_str(), mrays(row.rays_ms, n),
                  mrays(row.rays_single_ms, n), mrays(row.rays_packet_ms, n),
                  std::min(row.rays_single_ms, row.rays_packet_ms) / row.rays_ms, row.rays_single_off,
                  row.rays_packet_off);
    }
  }
  std::ofstream(json_path) << results.dump(2) << '\n';
  return 0;
}
