find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(raycast_tests
  exact/camera_test.cpp
  exact/first_hit_test.cpp
  exact/plane_test.cpp
  exact/property_test.cpp
  exact/sphere_test.cpp
  exact/triangle_test.cpp
  exact/watertight_test.cpp
  bvh/bvh_test.cpp
  bvh/bvh_memory_test.cpp
  bvh/corner_order_test.cpp
  queries/crossings_test.cpp
  queries/ray_queries_test.cpp
  render/golden_test.cpp
  render/hit_data_test.cpp
  render/render_pipeline_test.cpp
  render/render_test.cpp
  files/gltf_test.cpp
  files/mesh_io_test.cpp
  files/ply_test.cpp
  files/regression_test.cpp
  files/scene_io_test.cpp
  files/view_files_test.cpp
  cli/cli_float_test.cpp
  cli/cli_test.cpp
  support/closed_shapes.cpp
  support/test_support.cpp
)
target_compile_options(raycast_tests PRIVATE ${RAYCAST_COMPILE_OPTIONS} ${RAYCAST_TEST_COMPILE_OPTIONS})
# The tests' shared helpers ("support/..."), and the library's private headers, for the
# tests that check the fast path's parts ("bvh/...").
target_include_directories(raycast_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(raycast_tests PRIVATE raycast GTest::gtest_main PkgConfig::STB TBB::tbb nlohmann_json::nlohmann_json
  tinyexr::tinyexr)
target_compile_definitions(raycast_tests PRIVATE
  RAYCAST_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
  RAYCAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  RAYCAST_CLI="$<TARGET_FILE:raycast_cli>"
  RAYCAST_DEFAULT_SCENE="${RAYCAST_SCENE_DIR}/default.json")
add_dependencies(raycast_tests raycast_cli default_scene)
# A hang (say, a reader looping on a bad file) fails its test instead of stalling CI.
gtest_discover_tests(raycast_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
