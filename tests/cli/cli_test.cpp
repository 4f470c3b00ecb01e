// The command: bad input of every listed kind gets its exit code, a one-line message
// naming the file, the field and the problem, and no image written (issue 2, section 6).

#include <gtest/gtest.h>

#include <sys/mount.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fstream>

#include "support/test_support.h"

namespace raycast {
namespace {

namespace fs = std::filesystem;
using testing::run_raycast;
using testing::TemporaryFolder;

const std::string camera_json =
    R"("camera": {"type": "perspective", "focal_length": 1, "eye": [0,0,2], "up": [0,1,0],
                  "look": [0,0,-1], "width": 1.6, "height": 0.9})";

std::string scene_with_objects(const std::string& objects) {
  return "{" + camera_json + ", \"objects\": " + objects + "}";
}

std::string scene_with_camera(const std::string& camera) {
  return R"({"camera": )" + camera + R"(, "objects": []})";
}

std::string camera_with(const std::string& field, const std::string& value) {
  std::string fields[][2] = {{"type", "\"perspective\""}, {"focal_length", "1"}, {"eye", "[0,0,2]"},
                             {"up", "[0,1,0]"}, {"look", "[0,0,-1]"}, {"width", "1.6"}, {"height", "0.9"}};
  std::string text = "{";
  for (auto& [key, default_value] : fields) {
    if (key == field && value.empty()) continue;  // an empty value removes the field
    if (text.size() > 1) text += ", ";
    text += "\"" + key + "\": " + (key == field ? value : default_value);
  }
  return text + "}";
}

std::string binary_stl(std::uint32_t claimed_count, std::size_t actual_triangles) {
  std::string bytes(80, ' ');
  bytes.append(reinterpret_cast<const char*>(&claimed_count), 4);
  bytes.append(50 * actual_triangles, '\0');
  return bytes;
}

// One bad input: files to create, the command's arguments, and what must come back.
struct BadInput {
  std::string name;
  std::string scene;                                      // scene.json's text; empty: none written
  std::vector<std::pair<std::string, std::string>> files;  // other files to create
  std::vector<std::string> extra_arguments;
  int exit_code;
  std::vector<std::string> message_parts;  // each must appear in the one stderr line
};

std::vector<BadInput> bad_inputs() {
  const std::string sphere = R"({"type": "sphere", "center": [0,0,0], "radius": 1})";
  return {
      {"malformed_json", R"({"camera": {"type": )", {}, {}, 1, {"scene.json", "syntax error"}},
      {"empty_json", " \n", {}, {}, 1, {"scene.json", "empty"}},
      {"trailing_garbage", scene_with_objects("[]") + " {}", {}, {}, 1, {"scene.json", "syntax error"}},
      {"root_not_object", "[1, 2]", {}, {}, 1, {"scene.json", "must be a JSON object"}},
      {"missing_camera", R"({"objects": []})", {}, {}, 1, {"scene.json", "camera", "missing"}},
      {"missing_objects", "{" + camera_json + "}", {}, {}, 1, {"scene.json", "objects", "missing"}},
      {"missing_focal_length", scene_with_camera(camera_with("focal_length", "")), {}, {}, 1,
       {"scene.json", "camera.focal_length", "missing"}},
      {"missing_radius", scene_with_objects(R"([{"type": "sphere", "center": [0,0,0]}])"), {}, {}, 1,
       {"scene.json", "objects[0].radius", "missing"}},
      {"wrong_type_radius", scene_with_objects(R"([{"type": "sphere", "center": [0,0,0], "radius": "big"}])"),
       {}, {}, 1, {"scene.json", "objects[0].radius", "must be a number", "\"big\""}},
      {"wrong_type_bool", scene_with_camera(camera_with("width", "true")), {}, {}, 1,
       {"scene.json", "camera.width", "must be a number", "true"}},
      {"wrong_type_eye", scene_with_camera(camera_with("eye", "\"origin\"")), {}, {}, 1,
       {"scene.json", "camera.eye", "array of 3 numbers"}},
      {"wrong_type_object", scene_with_objects("[" + sphere + ", 7]"), {}, {}, 1,
       {"scene.json", "objects[1]", "must be a JSON object"}},
      {"short_vector", scene_with_camera(camera_with("eye", "[0,0]")), {}, {}, 1,
       {"scene.json", "camera.eye", "array of 3 numbers", "[0,0]"}},
      {"long_vector", scene_with_objects(R"([{"type": "sphere", "center": [0,0,0,1], "radius": 1}])"), {}, {}, 1,
       {"scene.json", "objects[0].center", "array of 3 numbers"}},
      {"vector_of_strings", scene_with_camera(camera_with("up", R"([0,"1",0])")), {}, {}, 1,
       {"scene.json", "camera.up[1]", "must be a number"}},
      {"overflowing_number", scene_with_objects(R"([{"type": "sphere", "center": [0,0,1e400], "radius": 1}])"),
       {}, {}, 1, {"scene.json", "1e400", "overflow"}},
      {"nan_spelled_out", scene_with_objects(R"([{"type": "sphere", "center": [0,0,NaN], "radius": 1}])"), {}, {}, 1,
       {"scene.json", "syntax error"}},
      {"infinity_spelled_out", scene_with_camera(camera_with("width", "Infinity")), {}, {}, 1,
       {"scene.json", "syntax error"}},
      {"negative_radius", scene_with_objects(R"([{"type": "sphere", "center": [0,0,0], "radius": -1}])"), {}, {}, 1,
       {"scene.json: objects[0].radius: must be a positive number, got -1"}},
      {"zero_radius", scene_with_objects(R"([{"type": "sphere", "center": [0,0,0], "radius": 0}])"), {}, {}, 1,
       {"scene.json: objects[0].radius: must be a positive number, got 0"}},
      {"zero_focal_length", scene_with_camera(camera_with("focal_length", "0")), {}, {}, 1,
       {"scene.json: camera.focal_length: must be a positive number, got 0"}},
      {"negative_width", scene_with_camera(camera_with("width", "-1.5")), {}, {}, 1,
       {"scene.json: camera.width: must be a positive number, got -1.5"}},
      {"zero_height", scene_with_camera(camera_with("height", "0")), {}, {}, 1,
       {"scene.json: camera.height: must be a positive number, got 0"}},
      {"zero_normal", scene_with_objects(R"([{"type": "plane", "point": [0,0,0], "normal": [0,0,0]}])"), {}, {}, 1,
       {"scene.json: objects[0].normal: must be a non-zero vector"}},
      {"zero_look", scene_with_camera(camera_with("look", "[0,0,0]")), {}, {}, 1,
       {"scene.json: camera.look: must be a non-zero vector"}},
      {"up_parallel_to_look", scene_with_camera(camera_with("up", "[0,0,3]")), {}, {}, 1,
       {"scene.json: camera.up: must not be parallel to look"}},
      {"unknown_object_type", scene_with_objects(R"([{"type": "cube"}])"), {}, {}, 1,
       {"scene.json: objects[0].type: unknown object type \"cube\""}},
      {"unknown_camera_type", scene_with_camera(camera_with("type", "\"orthographic\"")), {}, {}, 1,
       {"scene.json: camera.type: unknown camera type \"orthographic\""}},
      {"objects_not_array", "{" + camera_json + R"(, "objects": {"type": "sphere"}})", {}, {}, 1,
       {"scene.json: objects: must be an array"}},
      {"missing_mesh", scene_with_objects(R"([{"type": "soup", "stl": "nowhere.stl"}])"), {}, {}, 1,
       {"scene.json: objects[0].stl", "nowhere.stl", "no such file"}},
      {"mesh_is_folder", scene_with_objects(R"([{"type": "soup", "stl": "meshes"}])"), {{"meshes/keep", ""}}, {}, 1,
       {"scene.json: objects[0].stl", "meshes", "is a folder"}},
      {"soup_without_file", scene_with_objects(R"([{"type": "soup"}])"), {}, {}, 1,
       {"scene.json: objects[0]", "missing \"stl\" or \"mesh\""}},
      {"truncated_binary_stl", scene_with_objects(R"([{"type": "soup", "stl": "cut.stl"}])"),
       {{"cut.stl", binary_stl(10, 9)}}, {}, 1, {"scene.json: objects[0].stl", "cut.stl", "10 triangles", "truncated"}},
      {"stl_count_too_big", scene_with_objects(R"([{"type": "soup", "stl": "huge.stl"}])"),
       {{"huge.stl", binary_stl(0xFFFFFFFF, 2)}}, {}, 1, {"huge.stl", "4294967295 triangles", "214748364834 bytes"}},
      {"stl_too_short", scene_with_objects(R"([{"type": "soup", "stl": "tiny.stl"}])"), {{"tiny.stl", "xyz"}}, {}, 1,
       {"tiny.stl", "not an STL file"}},
      {"malformed_ascii_stl", scene_with_objects(R"([{"type": "soup", "stl": "bad.stl"}])"),
       {{"bad.stl", "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0\n"}}, {}, 1,
       {"bad.stl", "line 6", "malformed ASCII STL", "got the end of the file"}},
      {"ascii_stl_bad_number", scene_with_objects(R"([{"type": "soup", "stl": "bad.stl"}])"),
       {{"bad.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 zero\n"}}, {}, 1,
       {"bad.stl", "line 5", "expected a finite number, got \"zero\""}},
      {"unknown_mesh_format", scene_with_objects(R"([{"type": "soup", "mesh": "part.xyz"}])"), {{"part.xyz", "1 2 3"}},
       {}, 1, {"scene.json: objects[0].mesh", "unknown mesh format \".xyz\""}},
      {"triangle_limit", scene_with_objects(R"([{"type": "soup", "stl": "ten.stl"}])"),
       {{"ten.stl", binary_stl(10, 10)}}, {"--max-triangles", "5"}, 1,
       {"ten.stl", "10 triangles exceed the limit of 5", "--max-triangles"}},
      {"mesh_bytes_limit", scene_with_objects(R"([{"type": "soup", "stl": "ten.stl"}])"),
       {{"ten.stl", binary_stl(10, 10)}}, {"--max-mesh-bytes", "100"}, 1,
       {"ten.stl", "584 bytes exceed the limit of 100", "--max-mesh-bytes"}},
      {"deeply_nested_json", std::string(200000, '[') + std::string(200000, ']'), {}, {}, 1,
       {"scene.json", "nested deeper than"}},
      {"missing_scene_file", "", {}, {"nothing.json"}, 1, {"nothing.json", "cannot be read"}},
      {"scene_is_folder", "", {{"folder.json/keep", ""}}, {"folder.json"}, 1, {"folder.json", "is a folder"}},
      {"zero_width", scene_with_objects("[]"), {}, {"-W", "0"}, 2, {"--width", "0"}},
      {"negative_height", scene_with_objects("[]"), {}, {"-H", "-5"}, 2, {"-5"}},
      {"width_not_a_number", scene_with_objects("[]"), {}, {"-W", "wide"}, 2, {"wide"}},
      {"image_too_big", scene_with_objects("[]"), {}, {"-W", "100000", "-H", "100000"}, 2,
       {"10000000000 pixels", "limit of 268435456", "--max-pixels"}},
      {"unknown_option", scene_with_objects("[]"), {}, {"--colour"}, 2, {"--colour"}},
      {"unknown_format", scene_with_objects("[]"), {}, {"--format", "jpg"}, 2, {"jpg"}},
      {"unknown_pass", scene_with_objects("[]"), {}, {"--passes", "id,colour"}, 2, {"colour"}},
      {"output_folder_blocked", scene_with_objects("[]"), {{"blocker", "a file"}}, {"-o", "@/blocker/out"}, 1,
       {"blocker/out", "cannot create the output folder"}},
  };
}

// Shown by GoogleTest instead of the struct's bytes.
void PrintTo(const BadInput& bad, std::ostream* out) { *out << bad.name; }

class BadInputTest : public ::testing::TestWithParam<BadInput> {};

TEST_P(BadInputTest, ExitsWithOneLineMessageAndWritesNothing) {
  const BadInput& bad = GetParam();
  TemporaryFolder folder;
  for (const auto& [name, text] : bad.files) folder.write(name, text);
  std::vector<std::string> arguments{"render"};
  if (!bad.scene.empty()) arguments.push_back(folder.write("scene.json", bad.scene).string());
  const fs::path output = folder.path() / "out";
  bool output_given = false;
  for (std::string argument : bad.extra_arguments) {
    if (argument.starts_with("@/")) argument = (folder.path() / argument.substr(2)).string(), output_given = true;
    else if (argument.ends_with(".json")) argument = (folder.path() / argument).string();
    arguments.push_back(argument);
  }
  if (!output_given) arguments.insert(arguments.end(), {"-o", output.string()});
  const auto before = testing::list_files(folder.path());

  const auto result = run_raycast(arguments);

  EXPECT_EQ(result.exit_code, bad.exit_code) << result.err;
  ASSERT_FALSE(result.err.empty());
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  for (const std::string& part : bad.message_parts)
    EXPECT_NE(result.err.find(part), std::string::npos) << "missing \"" << part << "\" in: " << result.err;
  EXPECT_TRUE(result.out.empty()) << result.out;
  EXPECT_EQ(testing::list_files(folder.path()), before) << "files were written";
}

INSTANTIATE_TEST_SUITE_P(Section6, BadInputTest, ::testing::ValuesIn(bad_inputs()),
                         [](const auto& info) { return info.param.name; });

TEST(Command, MeshThatIsAFifoIsRefusedWithoutHanging) {
  TemporaryFolder folder;
  ASSERT_EQ(::mkfifo((folder.path() / "pipe.stl").c_str(), 0644), 0);
  const auto scene = folder.write("scene.json", scene_with_objects(R"([{"type": "soup", "stl": "pipe.stl"}])"));
  const auto result = run_raycast({"render", scene.string(), "-o", (folder.path() / "out").string()});
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.err.find("pipe.stl: is not a regular file"), std::string::npos) << result.err;
  EXPECT_FALSE(fs::exists(folder.path() / "out"));
}

// A tmpfs of a few kilobytes at `folder`, unmounted on destruction; mounting needs root.
class TinyDisk {
 public:
  TinyDisk(const fs::path& folder, const std::string& options) : folder_(folder) {
    fs::create_directories(folder);
    mounted_ = ::mount("tmpfs", folder.c_str(), "tmpfs", 0, options.c_str()) == 0;
  }
  ~TinyDisk() {
    if (mounted_) ::umount2(folder_.c_str(), MNT_DETACH);
  }
  bool mounted() const { return mounted_; }

 private:
  fs::path folder_;
  bool mounted_ = false;
};

std::string read_all(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(Command, FullDiskLeavesEarlierImagesUntouchedAndNoPartialFile) {
  TemporaryFolder folder;
  const fs::path disk = folder.path() / "disk";
  TinyDisk tiny(disk, "size=24k");
  if (!tiny.mounted()) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
  for (const char* name : {"id.png", "depth.png", "normal.png"}) std::ofstream(disk / name) << "earlier " << name;
  // The default scene's normal image at this size needs far more than the disk holds.
  const auto result = run_raycast({"render", "-o", disk.string(), "-W", "320", "-H", "180"});
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.err.find("No space left on device"), std::string::npos) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1) << result.err;
  EXPECT_EQ(testing::list_files(disk), (std::vector<std::string>{"depth.png", "id.png", "normal.png"}));
  for (const char* name : {"id.png", "depth.png", "normal.png"})
    EXPECT_EQ(read_all(disk / name), std::string("earlier ") + name);
}

TEST(Command, ReadOnlyFolderIsRefusedWithNothingWritten) {
  TemporaryFolder folder;
  const fs::path disk = folder.path() / "disk";
  TinyDisk read_only(disk, "size=64k,mode=0755");
  if (!read_only.mounted()) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
  std::ofstream(disk / "id.png") << "earlier";
  ASSERT_EQ(::mount("tmpfs", disk.c_str(), nullptr, MS_REMOUNT | MS_RDONLY, nullptr), 0);
  const auto scene = folder.write("scene.json", scene_with_objects("[]"));
  const auto result = run_raycast({"render", scene.string(), "-o", disk.string(), "-W", "8", "-H", "8"});
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.err.find("Read-only file system"), std::string::npos) << result.err;
  EXPECT_EQ(testing::list_files(disk), std::vector<std::string>{"id.png"});
  EXPECT_EQ(read_all(disk / "id.png"), "earlier");
}

TEST(Command, RendersTheThreeImagesAndStats) {
  TemporaryFolder folder;
  const auto scene = folder.write("scene.json", scene_with_objects(R"([{"type": "sphere", "center": [0,0,0], "radius": 0.5}])"));
  const auto result = run_raycast({"render", scene.string(), "-o", (folder.path() / "out" / "deep").string(),
                                   "-W", "40", "-H", "30", "--stats"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_EQ(testing::list_files(folder.path() / "out" / "deep"),
            (std::vector<std::string>{"depth.png", "id.png", "normal.png"}));
  const Image id = testing::read_png(folder.path() / "out" / "deep" / "id.png");
  EXPECT_EQ(id.width, 40);
  EXPECT_EQ(id.height, 30);
  for (const char* key : {"\"scene\"", "\"width\":40", "\"height\":30", "\"objects\":1", "\"triangles\":0",
                          "\"load_ms\"", "\"build_ms\"", "\"render_ms\"", "\"mrays_per_s\"", "\"threads\""})
    EXPECT_NE(result.out.find(key), std::string::npos) << key << " not in " << result.out;
  EXPECT_EQ(std::count(result.out.begin(), result.out.end(), '\n'), 1);
}

TEST(Command, PpmAndChosenPasses) {
  TemporaryFolder folder;
  const auto scene = folder.write("scene.json", scene_with_objects("[]"));
  const auto result = run_raycast({"render", scene.string(), "-o", folder.path().string(), "-W", "4", "-H", "3",
                                   "--format", "ppm", "--passes", "depth,normal"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_EQ(testing::list_files(folder.path()), (std::vector<std::string>{"depth.ppm", "normal.ppm", "scene.json"}));
  EXPECT_EQ(fs::file_size(folder.path() / "depth.ppm"), std::string("P5\n4 3\n255\n").size() + 12);
  EXPECT_EQ(fs::file_size(folder.path() / "normal.ppm"), std::string("P6\n4 3\n255\n").size() + 36);
}

TEST(Command, EmptyMeshRendersBlack) {
  TemporaryFolder folder;
  folder.write("empty.stl", binary_stl(0, 0));
  const auto scene = folder.write("scene.json", scene_with_objects(R"([{"type": "soup", "stl": "empty.stl"}])"));
  const auto result = run_raycast({"render", scene.string(), "-o", folder.path().string(), "-W", "8", "-H", "8"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const Image id = testing::read_png(folder.path() / "id.png");
  EXPECT_TRUE(std::all_of(id.pixels.begin(), id.pixels.end(), [](auto p) { return p == 0; }));
}

TEST(Command, DefaultSceneRendersWithoutArguments) {
  TemporaryFolder folder;
  const auto result = run_raycast({"render", "-o", folder.path().string(), "-W", "64", "-H", "36", "--stats"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("default.json"), std::string::npos);
  const Image id = testing::read_png(folder.path() / "id.png");
  // All four primitive kinds and a mesh of at least 10,000 triangles.
  EXPECT_NE(result.out.find("\"objects\":6"), std::string::npos) << result.out;
  const auto at = result.out.find("\"triangles\":");
  ASSERT_NE(at, std::string::npos);
  EXPECT_GE(std::stoll(result.out.substr(at + 12)), 10000);
  EXPECT_GT(std::count_if(id.pixels.begin(), id.pixels.end(), [](auto p) { return p != 0; }), 100);
}

TEST(Command, HelpAndVersion) {
  const auto version = run_raycast({"--version"});
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_NE(version.out.find("raycast 0."), std::string::npos);
  const auto help = run_raycast({"render", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  for (const char* option : {"--output", "--width", "--height", "--format", "--passes", "--stats"})
    EXPECT_NE(help.out.find(option), std::string::npos) << option;
  EXPECT_EQ(run_raycast({}).exit_code, 2);
  EXPECT_EQ(run_raycast({"paint"}).exit_code, 2);
}

}  // namespace
}  // namespace raycast
