// The command's issue-11 parts: float data files against the library's exact hits, camera
// options against scene files, orbits and cameras.json, the progress bar, messages for
// bad command lines, and `raycast info`.

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "raycast/first_hit.h"
#include "raycast/mesh_gen.h"
#include "raycast/mesh_io.h"
#include "raycast/scene_io.h"
#include "support/test_support.h"

namespace raycast {
namespace {

namespace fs = std::filesystem;
using testing::run_raycast;
using testing::TemporaryFolder;

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

std::string camera_json(const std::string& eye, const std::string& look, const std::string& up, double focal,
                        double width, double height) {
  std::ostringstream text;
  text.precision(17);
  text << R"({"type": "perspective", "focal_length": )" << focal << R"(, "eye": [)" << eye << R"(], "up": [)" << up
       << R"(], "look": [)" << look << R"(], "width": )" << width << R"(, "height": )" << height << "}";
  return text.str();
}

// Two spheres, a triangle, a plane and a closed mesh (written beside the scene as STL).
std::string scene_with_camera(const std::string& camera) {
  return R"({"camera": )" + camera + R"(, "objects": [
      {"type": "sphere", "center": [-0.6, 0, 0], "radius": 0.4},
      {"type": "sphere", "center": [0.7, 0.2, -0.5], "radius": 0.3},
      {"type": "triangle", "corners": [[-1, -0.5, 0.3], [0, -0.4, 0.2], [-0.5, 0.2, 0.1]]},
      {"type": "plane", "point": [0, -0.6, 0], "normal": [0, 1, 0]},
      {"type": "soup", "stl": "ball.stl"}]})";
}

const std::string scene_camera = camera_json("0, 0.2, 4", "0, 0, -1", "0, 1, 0", 2, 1.6, 0.9);

fs::path write_scene(const TemporaryFolder& folder, const std::string& name, const std::string& camera) {
  if (!fs::exists(folder.path() / "ball.stl")) save_stl(make_uv_sphere({0.2, -0.1, 0.4}, 0.35, 10, 14), folder.path() / "ball.stl");
  return folder.write(name, scene_with_camera(camera));
}

// The data of one NPY file (format 1.0) after its header.
std::string npy_data(const fs::path& path, const std::string& expected_descr) {
  const std::string bytes = read_bytes(path);
  EXPECT_EQ(bytes.substr(0, 6), "\x93NUMPY") << path;
  const std::size_t header = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
  EXPECT_NE(bytes.substr(10, header).find("'descr': '" + expected_descr + "'"), std::string::npos) << path;
  return bytes.substr(10 + header);
}

TEST(CommandFloatData, NpyFilesHoldTheExactHitsBitForBit) {
  TemporaryFolder folder;
  const fs::path scene_path = write_scene(folder, "scene.json", scene_camera);
  const auto result = run_raycast({"render", scene_path.string(), "-o", (folder.path() / "out").string(), "-W", "29",
                                   "-H", "17", "--format", "npy"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const Scene scene = load_scene(scene_path);
  const std::string t = npy_data(folder.path() / "out" / "t.npy", "<f8");
  const std::string object = npy_data(folder.path() / "out" / "object.npy", "<i4");
  const std::string position = npy_data(folder.path() / "out" / "position.npy", "<f8");
  const std::string normal = npy_data(folder.path() / "out" / "normal_vector.npy", "<f4");
  ASSERT_EQ(t.size(), 8u * 29 * 17);
  ASSERT_EQ(position.size(), 3 * 8u * 29 * 17);
  int hits = 0;
  for (int i = 0; i < 17; ++i)
    for (int j = 0; j < 29; ++j) {
      const std::size_t p = static_cast<std::size_t>(i) * 29 + j;
      const Ray ray = viewing_ray(scene.camera, i, j, 29, 17);
      const std::optional<Hit> hit = first_hit(scene, ray, 1.0);
      double file_t;
      std::int32_t file_object;
      std::memcpy(&file_t, &t[8 * p], 8);
      std::memcpy(&file_object, &object[4 * p], 4);
      EXPECT_EQ(file_object, hit ? hit->object : -1);
      if (!hit) {
        EXPECT_TRUE(std::isinf(file_t));
        continue;
      }
      ++hits;
      EXPECT_EQ(std::bit_cast<std::uint64_t>(file_t), std::bit_cast<std::uint64_t>(hit->t)) << i << "," << j;
      double file_position[3];
      float file_normal[3];
      std::memcpy(file_position, &position[24 * p], 24);
      std::memcpy(file_normal, &normal[12 * p], 12);
      const Eigen::Vector3d expected = ray.origin + hit->t * ray.direction;
      for (int axis = 0; axis < 3; ++axis) {
        EXPECT_EQ(std::bit_cast<std::uint64_t>(file_position[axis]), std::bit_cast<std::uint64_t>(expected[axis]));
        EXPECT_EQ(file_normal[axis], static_cast<float>(hit->normal[axis]));
      }
    }
  EXPECT_GT(hits, 200);
}

TEST(CommandFloatData, ExrAndChosenPasses) {
  TemporaryFolder folder;
  const fs::path scene_path = write_scene(folder, "scene.json", scene_camera);
  const fs::path out = folder.path() / "out";
  auto result = run_raycast({"render", scene_path.string(), "-o", out.string(), "-W", "16", "-H", "9", "--format",
                             "exr", "--passes", "t,object"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_EQ(testing::list_files(out), std::vector<std::string>{"hits.exr"});
  EXPECT_EQ(read_bytes(out / "hits.exr").substr(0, 4), "\x76\x2f\x31\x01");  // the OpenEXR magic number
  result = run_raycast({"render", scene_path.string(), "-o", out.string(), "-W", "16", "-H", "9", "--format", "npy",
                        "--passes", "distance,primitive"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_EQ(testing::list_files(out), (std::vector<std::string>{"distance.npy", "hits.exr", "primitive.npy"}));
}

// The images of a render, by file name.
std::map<std::string, std::string> render_files(const std::vector<std::string>& arguments, const fs::path& out) {
  std::vector<std::string> words{"render"};
  words.insert(words.end(), arguments.begin(), arguments.end());
  words.insert(words.end(), {"-o", out.string(), "-W", "48", "-H", "27", "--format", "npy", "--passes", "t,object,normal_vector"});
  const auto result = run_raycast(words);
  EXPECT_EQ(result.exit_code, 0) << result.err;
  std::map<std::string, std::string> files;
  for (const std::string& name : testing::list_files(out)) files[name] = read_bytes(out / name);
  return files;
}

TEST(CommandCamera, OverridesEqualASceneFileWithThatCamera) {
  TemporaryFolder folder;
  const fs::path original = write_scene(folder, "scene.json", scene_camera);
  // Every field overridden.
  const fs::path wanted = write_scene(folder, "wanted.json", camera_json("1, 1, 3", "-0.25, -0.25, -0.75", "0.1, 1, 0", 1.5, 1.6, 0.9));
  const auto overridden = render_files({original.string(), "--eye", "1,1,3", "--look", "-0.25,-0.25,-0.75", "--up",
                                        "0.1,1,0", "--focal-length", "1.5"}, folder.path() / "a");
  EXPECT_EQ(overridden, render_files({wanted.string()}, folder.path() / "b"));
  EXPECT_EQ(overridden.size(), 3u);
  // --look-at is the point: look = point - eye.
  EXPECT_EQ(render_files({original.string(), "--eye", "1,1,3", "--look-at", "0.75,0.75,2.25", "--up", "0.1,1,0",
                          "--focal-length", "1.5"}, folder.path() / "c"),
            overridden);
  // The eye alone keeps the scene's frame.
  const fs::path moved = write_scene(folder, "moved.json", camera_json("0.3, 0, 5", "0, 0, -1", "0, 1, 0", 2, 1.6, 0.9));
  EXPECT_EQ(render_files({original.string(), "--eye", "0.3,0,5"}, folder.path() / "d"),
            render_files({moved.string()}, folder.path() / "e"));
  // And the overrides change the picture.
  EXPECT_NE(render_files({original.string()}, folder.path() / "f"), overridden);
}

TEST(CommandCamera, OrbitViewsAndCamerasJson) {
  TemporaryFolder folder;
  const fs::path scene = write_scene(folder, "scene.json", scene_camera);
  const fs::path out = folder.path() / "orbit";
  const auto result = run_raycast({"render", scene.string(), "-o", out.string(), "-W", "32", "-H", "18", "--orbit", "4",
                                   "--look-at", "0,0,0", "--eye", "0,1,4", "--up", "0,1,0", "--fov", "40"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const std::vector<std::string> expected{"0000/depth.png", "0000/id.png", "0000/normal.png", "0001/depth.png",
                                          "0001/id.png", "0001/normal.png", "0002/depth.png", "0002/id.png",
                                          "0002/normal.png", "0003/depth.png", "0003/id.png", "0003/normal.png",
                                          "cameras.json"};
  EXPECT_EQ(testing::list_files(out), expected);
  const nlohmann::json cameras = nlohmann::json::parse(read_bytes(out / "cameras.json"));
  ASSERT_EQ(cameras["views"].size(), 4u);
  const double height = 2 * std::tan(40 * std::numbers::pi / 360);  // focal length 2 (the scene's) x tan(fov / 2) x 2
  for (std::size_t k = 0; k < 4; ++k) {
    const nlohmann::json& camera = cameras["views"][k]["camera"];
    EXPECT_EQ(cameras["views"][k]["folder"], (std::vector<std::string>{"0000", "0001", "0002", "0003"})[k]);
    const Eigen::Vector3d eye(camera["eye"][0], camera["eye"][1], camera["eye"][2]);
    const Eigen::Vector3d look(camera["look"][0], camera["look"][1], camera["look"][2]);
    EXPECT_NEAR(eye.y(), 1, 1e-12);  // the eye's height
    EXPECT_NEAR(eye.norm(), std::sqrt(17.0), 1e-12);  // and distance from the look-at point
    EXPECT_NEAR(look.normalized().dot(-eye.normalized()), 1, 1e-12);  // looking at it
    EXPECT_NEAR(camera["height"].get<double>(), 2 * height, 1e-12);
    EXPECT_NEAR(camera["width"].get<double>(), 2 * height * 32 / 18, 1e-12);
    // Each view's images are the scene file's with that view's camera.
    const fs::path view_scene = folder.write("view.json", scene_with_camera(camera.dump()));
    const fs::path view_out = folder.path() / ("view" + std::to_string(k));
    ASSERT_EQ(run_raycast({"render", view_scene.string(), "-o", view_out.string(), "-W", "32", "-H", "18"}).exit_code, 0);
    for (const char* image : {"id.png", "depth.png", "normal.png"})
      EXPECT_EQ(read_bytes(view_out / image), read_bytes(out / cameras["views"][k]["folder"].get<std::string>() / image))
          << k << " " << image;
  }
  // The quarter turn moved the eye from +z to +x (counter-clockwise seen from +y).
  EXPECT_NEAR(cameras["views"][1]["camera"]["eye"][0].get<double>(), 4, 1e-12);
  EXPECT_NE(read_bytes(out / "0000/id.png"), read_bytes(out / "0001/id.png"));
}

TEST(CommandCamera, FailedOrbitLeavesNothingBehind) {
  TemporaryFolder folder;
  const fs::path scene = write_scene(folder, "scene.json", scene_camera);
  const fs::path out = folder.path() / "orbit";
  fs::create_directories(out);
  std::ofstream(out / "0001") << "a file where view 1's folder would go";
  const auto result = run_raycast({"render", scene.string(), "-o", out.string(), "-W", "16", "-H", "9", "--orbit", "3",
                                   "--format", "npy"});
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.err.find("0001: cannot create the output folder"), std::string::npos) << result.err;
  // View 0 was cast and its files written to temporaries: all gone, with its folder.
  EXPECT_EQ(testing::list_files(out), std::vector<std::string>{"0001"});
  EXPECT_FALSE(fs::exists(out / "0000"));
}

TEST(CommandProgress, OnlyOnATerminalOrWhenAsked) {
  TemporaryFolder folder;
  // Renders that would take hours, stopped by timeout(1) after 2.5 s: the automatic bar
  // appears once a second has passed, if stderr is a terminal.
  const std::string endless = std::string(RAYCAST_CLI) + " render " + RAYCAST_DEFAULT_SCENE + " -o " +
                              (folder.path() / "out").string() + " -W 64 -H 36 --repeat 1000000";
  const fs::path log = folder.path() / "stderr.log";
  auto run = [&](const std::string& command) {
    const int status = std::system((command + " > " + log.string() + " 2>&1").c_str());
    EXPECT_NE(status, -1);
    return read_bytes(log);
  };
  // On a terminal (a pseudo-terminal made by script(1)): the bar, unless --quiet.
  const std::string bar = run("script -qec 'timeout 2.5 " + endless + "' /dev/null");
  EXPECT_NE(bar.find("%"), std::string::npos) << bar;
  EXPECT_NE(bar.find("Mrays/s"), std::string::npos) << bar;
  EXPECT_NE(bar.find(" s left"), std::string::npos) << bar;
  EXPECT_EQ(run("script -qec 'timeout 2.5 " + endless + " --quiet' /dev/null").find("%"), std::string::npos);
  // Into a pipe: nothing.
  EXPECT_EQ(run("timeout 2.5 " + endless + " 2>&1 | cat"), "");
  EXPECT_FALSE(fs::exists(folder.path() / "out" / "id.png"));  // stopped: no partial output

  // --progress draws it into a file too, ending at 100%.
  const auto result = run_raycast({"render", RAYCAST_DEFAULT_SCENE, "-o", (folder.path() / "quick").string(), "-W", "64",
                                   "-H", "36", "--progress"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.err.find("100%"), std::string::npos) << result.err;
  EXPECT_EQ(run_raycast({"render", RAYCAST_DEFAULT_SCENE, "-o", (folder.path() / "quick").string(), "-W", "64", "-H",
                         "36"}).err, "");
}

TEST(CommandMessages, BadValuesGetOneLineAndExitTwo) {
  TemporaryFolder folder;
  const fs::path scene = write_scene(folder, "scene.json", scene_camera);
  const fs::path out = folder.path() / "out";
  const struct {
    std::vector<std::string> arguments;
    std::string message;
  } cases[] = {
      {{"-W", "0"}, "raycast: --width: must be a positive whole number, got 0"},
      {{"-H", "2.5"}, "raycast: --height: must be a positive whole number, got 2.5"},
      {{"--threads", "many"}, "raycast: --threads: must be a positive whole number, got many"},
      {{"--eye", "1,nan,2"}, "raycast: --eye: must be three finite numbers x,y,z, got 1,nan,2"},
      {{"--eye", "1,2"}, "raycast: --eye: must be three numbers x,y,z, got 1,2"},
      {{"--look", "0,0,0"}, "raycast: --look: must not be zero"},
      {{"--up", "0,0,-3"}, "raycast: --up: the up direction must not be parallel to the view direction"},
      {{"--look-at", "0,0.2,4"}, "raycast: --look-at: must differ from the eye"},
      {{"--focal-length", "inf"}, "raycast: --focal-length: must be a positive finite number, got inf"},
      {{"--fov", "180"}, "raycast: --fov: must be between 0 and 180 degrees, got 180"},
      {{"--orbit", "0"}, "raycast: --orbit: must be a positive whole number, got 0"},
      {{"--orbit", "-3"}, "raycast: --orbit: must be a positive whole number, got -3"},
      {{"--format", "jpg"}, "raycast: --format: unknown value \"jpg\""},
      {{"--format", "npy", "--passes", "id"}, "raycast: --passes: unknown value \"id\" (expected t, distance"},
      {{"--passes", "t"}, "raycast: --passes: unknown value \"t\" (expected id, depth, normal)"},
      {{"--look", "0,0,-1", "--look-at", "0,0,0"}, "excludes"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> words{"render", scene.string(), "-o", out.string()};
    words.insert(words.end(), c.arguments.begin(), c.arguments.end());
    const auto result = run_raycast(words);
    EXPECT_EQ(result.exit_code, 2) << c.message;
    EXPECT_NE(result.err.find(c.message), std::string::npos) << result.err;
    EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
    EXPECT_FALSE(fs::exists(out)) << c.message;
  }
  const auto help = run_raycast({"render", "--help"});
  EXPECT_NE(help.out.find("Usage: raycast render"), std::string::npos) << help.out;
  for (const char* option : {"--eye", "--look-at", "--up", "--focal-length", "--fov", "--orbit", "--progress", "--quiet"})
    EXPECT_NE(help.out.find(option), std::string::npos) << option;
}

TEST(CommandInfo, CourseBunnyAndGeneratedMeshes) {
  if (const auto seeds = testing::seed_scenes_folder()) {
    const auto result = run_raycast({"info", (*seeds / "data" / "bunny.json").string(), "--json"});
    ASSERT_EQ(result.exit_code, 0) << result.err;
    const nlohmann::json info = nlohmann::json::parse(result.out);
    EXPECT_EQ(info["objects"][0]["type"], "soup");
    EXPECT_EQ(info["objects"][0]["triangles"], 1000);
    EXPECT_EQ(info["objects"][0]["format"], "stl (binary)");
    EXPECT_EQ(info["objects"][0]["file_bytes"], 50084);
    EXPECT_EQ(info["objects"][1]["type"], "plane");
    EXPECT_EQ(info["triangles"], 1000);
    const auto text = run_raycast({"info", (*seeds / "data" / "bunny.json").string()});
    EXPECT_NE(text.out.find("1000 triangles"), std::string::npos) << text.out;
  } else {
    std::cout << "[  SKIPPED ] course scenes not found\n";
  }
  TemporaryFolder folder;
  const Mesh ball = make_uv_sphere({0, 0, 0}, 1, 6, 8);
  save_stl(ball, folder.path() / "ball.stl");
  Mesh open = ball;
  open.triangles.resize(open.triangles.size() - 3);
  save_stl(open, folder.path() / "open.stl");
  const fs::path scene = folder.write("scene.json", R"({"camera": )" + scene_camera + R"(, "objects": [
      {"type": "sphere", "center": [3, 0, 0], "radius": 0.5},
      {"type": "soup", "stl": "ball.stl"}, {"type": "soup", "mesh": "open.stl"}]})");
  const auto result = run_raycast({"info", scene.string(), "--json"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json info = nlohmann::json::parse(result.out);
  EXPECT_EQ(info["objects"][0]["type"], "sphere");
  EXPECT_EQ(info["objects"][1]["triangles"], ball.triangles.size());
  EXPECT_EQ(info["objects"][1]["closed"], true);
  EXPECT_EQ(info["objects"][1]["degenerate_triangles"], 0);
  EXPECT_EQ(info["objects"][1]["distinct_vertices"], ball.vertices.size());
  EXPECT_EQ(info["objects"][2]["closed"], false);
  EXPECT_EQ(info["bounds"]["upper"][0], 3.5);  // the sphere's right side
  EXPECT_EQ(info["camera"]["focal_length"], 2);
  // Bad input: exit 1 with the usual message.
  const fs::path bad = folder.write("bad.json", R"({"camera": )" + scene_camera + R"(, "objects": [{"type": "soup", "stl": "none.stl"}]})");
  const auto failed = run_raycast({"info", bad.string()});
  EXPECT_EQ(failed.exit_code, 1);
  EXPECT_NE(failed.err.find("objects[0].stl"), std::string::npos) << failed.err;
}

}  // namespace
}  // namespace raycast
