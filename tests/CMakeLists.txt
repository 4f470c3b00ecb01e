find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(raycast_tests
  bvh_test.cpp
  corner_order_test.cpp
  render_pipeline_test.cpp
  camera_test.cpp
  cli_test.cpp
  cli_float_test.cpp
  closed_shapes.cpp
  crossings_test.cpp
  first_hit_test.cpp
  gltf_test.cpp
  golden_test.cpp
  hit_data_test.cpp
  mesh_io_test.cpp
  plane_test.cpp
  ply_test.cpp
  property_test.cpp
  ray_queries_test.cpp
  regression_test.cpp
  render_test.cpp
  scene_io_test.cpp
  sphere_test.cpp
  test_support.cpp
  triangle_test.cpp
  view_files_test.cpp
  watertight_test.cpp
)
target_compile_options(raycast_tests PRIVATE ${RAYCAST_COMPILE_OPTIONS})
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
