// One view's files (view_files.h), the code the command and raycast-batch share: the names a
// view writes, its bytes against encoding the render and the hit maps directly, the exact
// path's bytes equal to the fast path's, settings refused with the pass named, cameras.json's numbers.

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "raycast/bvh.h"
#include "raycast/hit_data_io.h"
#include "raycast/image_io.h"
#include "raycast/mesh_gen.h"
#include "raycast/view_files.h"
#include "support/test_support.h"

namespace raycast {
namespace {

namespace fs = std::filesystem;
using testing::TemporaryFolder;

std::vector<unsigned char> read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

Scene test_scene() {
  Scene scene;
  scene.camera = make_camera({0.1, 0.3, 4}, {0, -0.05, -1}, {0, 1, 0}, 1.5, 1.6, 0.9);
  scene.objects.push_back(Sphere{{-0.6, 0, 0}, 0.4});
  scene.objects.push_back(make_uv_sphere({0.5, 0.1, -0.2}, 0.45, 12, 16));
  scene.objects.push_back(Plane{{0, -0.6, 0}, {0, 1, 0}});
  return scene;
}

TEST(ViewFiles, NamesOfEachFormat) {
  EXPECT_EQ(view_file_names(make_view_settings(4, 2, ViewFormat::png, {})),
            (std::vector<std::string>{"id.png", "depth.png", "normal.png"}));
  EXPECT_EQ(view_file_names(make_view_settings(4, 2, ViewFormat::ppm, {"normal", "id"})),
            (std::vector<std::string>{"id.ppm", "normal.ppm"}));
  EXPECT_EQ(view_file_names(make_view_settings(4, 2, ViewFormat::npy, {"position", "t"})),
            (std::vector<std::string>{"t.npy", "position.npy"}));
  EXPECT_EQ(view_file_names(make_view_settings(4, 2, ViewFormat::npy, {})).size(), hit_pass_names().size());
  EXPECT_EQ(view_file_names(make_view_settings(4, 2, ViewFormat::exr, {"object"})), std::vector<std::string>{"hits.exr"});
}

TEST(ViewFiles, RefusesPassesOfAnotherFormatAndEmptySizes) {
  EXPECT_THROW(make_view_settings(4, 2, ViewFormat::png, {"t"}), std::invalid_argument);
  EXPECT_THROW(make_view_settings(4, 2, ViewFormat::npy, {"depth"}), std::invalid_argument);
  EXPECT_THROW(make_view_settings(0, 2, ViewFormat::png, {}), std::invalid_argument);
  EXPECT_THROW(view_format("jpg"), std::invalid_argument);
  try {
    make_view_settings(4, 2, ViewFormat::png, {"id", "dept"});
    FAIL() << "no error";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("\"dept\""), std::string::npos) << error.what();
  }
}

TEST(ViewFiles, BytesAreTheEncodedRenderAndMapsOnBothPaths) {
  const Scene scene = test_scene();
  const SceneBvh bvh = build_scene_bvh(scene);
  Camera camera = scene.camera;
  camera.eye.x() += 0.25;  // not the scene's camera: the view's own camera must be used
  TemporaryFolder folder;

  const ViewSettings images = make_view_settings(48, 27, ViewFormat::png, {});
  write_view(scene, &bvh, camera, images, folder.path() / "fast");
  write_view(scene, nullptr, camera, images, folder.path() / "exact");
  RenderOptions options;
  options.width = 48;
  options.height = 27;
  const Images expected = render(scene, bvh, camera, options);
  EXPECT_EQ(read_file(folder.path() / "fast" / "id.png"), encode_image(expected.id, ImageFormat::png));
  EXPECT_EQ(read_file(folder.path() / "fast" / "depth.png"), encode_image(expected.depth, ImageFormat::png));
  EXPECT_EQ(read_file(folder.path() / "fast" / "normal.png"), encode_image(expected.normal, ImageFormat::png));
  for (const std::string& name : view_file_names(images))
    EXPECT_EQ(read_file(folder.path() / "exact" / name), read_file(folder.path() / "fast" / name)) << name;

  const ViewSettings floats = make_view_settings(48, 27, ViewFormat::npy, {"t", "normal_vector"});
  write_view(scene, &bvh, camera, floats, folder.path() / "npy");
  const HitMaps maps = cast_hit_maps(scene, bvh, camera, 48, 27, floats.hit_passes);
  EXPECT_EQ(read_file(folder.path() / "npy" / "t.npy"), encode_npy(maps, "t"));
  EXPECT_EQ(read_file(folder.path() / "npy" / "normal_vector.npy"), encode_npy(maps, "normal_vector"));
  EXPECT_EQ(testing::list_files(folder.path() / "npy"), (std::vector<std::string>{"normal_vector.npy", "t.npy"}));
}

TEST(ViewFiles, CamerasListingReadsBackAsTheCameras) {
  const Camera a = make_camera({1, 2, 3}, {-1, -2, -3}, {0, 1, 0}, 1.25, 1.6, 0.9);
  const Camera b = make_camera({-0.5, 0, 4}, {0.1, 0, -1}, {0, 1, 0.2}, 2, 1, 1);
  const nlohmann::json listing = nlohmann::json::parse(cameras_listing("scenes/x.json", {a, b}));
  EXPECT_EQ(listing["scene"], "scenes/x.json");
  ASSERT_EQ(listing["views"].size(), 2u);
  EXPECT_EQ(listing["views"][1]["folder"], "0001");
  const nlohmann::json& camera = listing["views"][1]["camera"];
  const auto vector = [](const nlohmann::json& v) {
    return Eigen::Vector3d(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
  };
  // The frame itself is written (look = -w, up = v), each number reading back to its bits.
  EXPECT_EQ(camera["type"], "perspective");
  EXPECT_EQ(vector(camera["eye"]), b.eye);
  EXPECT_EQ(vector(camera["look"]), Eigen::Vector3d(-b.w));
  EXPECT_EQ(vector(camera["up"]), b.v);
  EXPECT_EQ(camera["focal_length"].get<double>(), b.focal_length);
  EXPECT_EQ(camera["width"].get<double>(), b.width);
  EXPECT_EQ(camera["height"].get<double>(), b.height);
  EXPECT_EQ(view_folder_name(12345), "12345");
}

}  // namespace
}  // namespace raycast
