cmake_minimum_required(VERSION 3.25)
project(raycast VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(RAYCAST_BUILD_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(RAYCAST_WARNINGS_AS_ERRORS "Treat warnings as errors" OFF)
option(RAYCAST_BUILD_BENCH "Build the benchmark (raycast_bench; Embree 3 columns when found)" ${PROJECT_IS_TOP_LEVEL})
option(RAYCAST_BUILD_FUZZERS "Build the libFuzzer targets (needs clang)" OFF)
# Extra options for the tests' own code (the sanitizer preset builds it at -O1 -g1: its
# heavy work is in the library, and the tests' files are the slowest to compile there).
set(RAYCAST_TEST_COMPILE_OPTIONS "" CACHE STRING "Extra compile options for the tests' own files")
option(RAYCAST_BUILD_PYTHON "Build the Python extension module (nanobind; pip install . sets it)" OFF)
if(RAYCAST_BUILD_PYTHON)
  # The library is linked into a shared extension module.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(TBB REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(tinyexr REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)

# Exactness: a*b - c*d must round the same way wherever it is written, so the
# compiler may not fuse it into an FMA (the watertight triangle test relies on it).
set(RAYCAST_COMPILE_OPTIONS -Wall -Wextra -Wpedantic -ffp-contract=off)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 reports false -Wrestrict positives inside std::string (GCC bug 105329).
  list(APPEND RAYCAST_COMPILE_OPTIONS -Wno-restrict)
endif()
if(RAYCAST_WARNINGS_AS_ERRORS)
  list(APPEND RAYCAST_COMPILE_OPTIONS -Werror)
endif()

add_library(raycast
  # exact/: the textbook path: camera, one file per shape, first_hit
  src/exact/barycentric.cpp
  src/exact/camera.cpp
  src/exact/first_hit.cpp
  src/exact/mesh.cpp
  src/exact/plane.cpp
  src/exact/scene.cpp
  src/exact/sphere.cpp
  src/exact/triangle.cpp
  # bvh/: the fast path: building and walking the BVH
  src/bvh/bvh_build.cpp
  src/bvh/bvh_collapse.cpp
  src/bvh/bvh_memory.cpp
  src/bvh/bvh_refs.cpp
  src/bvh/bvh_sah.cpp
  src/bvh/bvh_traverse.cpp
  src/bvh/bvh_traverse_generic.cpp
  # queries/: first hits of caller arrays, crossings, occluded, batches
  src/queries/cast_rays.cpp
  src/queries/crossings.cpp
  src/queries/crossings_bvh.cpp
  src/queries/occluded.cpp
  src/queries/ray_queries.cpp
  # render/: images from viewing rays
  src/render/hit_maps.cpp
  src/render/orbit.cpp
  src/render/render.cpp
  # mesh/: procedural meshes, mesh facts (closedness, welding)
  src/mesh/closed_mesh.cpp
  src/mesh/mesh_gen.cpp
  src/mesh/mesh_info.cpp
  # mesh_io/: mesh files
  src/mesh_io/gltf_reader.cpp
  src/mesh_io/mesh_io.cpp
  src/mesh_io/obj_reader.cpp
  src/mesh_io/ply_reader.cpp
  src/mesh_io/stl_reader.cpp
  # files/: scene files, images, hit data, atomic writes, errors
  src/files/atomic_write.cpp
  src/files/error.cpp
  src/files/hit_data_io.cpp
  src/files/image_io.cpp
  src/files/image_read.cpp
  src/files/scene_io.cpp
  src/files/view_files.cpp
)
add_library(raycast::raycast ALIAS raycast)
# The SIMD traversal kernel: only its own file is built for AVX2, and it is called
# only when the CPU reports AVX2 at run time, so the library runs on any x86-64.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  target_sources(raycast PRIVATE src/bvh/bvh_traverse_avx2.cpp)
  set_source_files_properties(src/bvh/bvh_traverse_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
  target_sources(raycast PRIVATE src/queries/crossings_avx2.cpp)
  set_source_files_properties(src/queries/crossings_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
  # The AVX-512 leaf test likewise (AVX-512F). -mfma only because Eigen's headers refuse
  # -mavx512f without it; -ffp-contract=off still keeps every multiply and add separate.
  target_sources(raycast PRIVATE src/bvh/bvh_leaf_avx512.cpp)
  set_source_files_properties(src/bvh/bvh_leaf_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f;-mfma")
  target_compile_definitions(raycast PRIVATE RAYCAST_HAVE_SIMD_KERNELS)
endif()
target_include_directories(raycast PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
# The library's private headers, named by their folder ("bvh/bvh_leaf.h").
target_include_directories(raycast PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(raycast PRIVATE ${RAYCAST_COMPILE_OPTIONS})
target_link_libraries(raycast
  PUBLIC Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json TBB::tbb tinyobjloader::tinyobjloader_double PkgConfig::STB
          tinyexr::tinyexr TinyGLTF::TinyGLTF)

# The viewer (`raycast view`), linked into the command.
add_subdirectory(viewer)

# The command.
add_executable(raycast_cli
  cli/main.cpp
  cli/camera_options.cpp
  cli/command.cpp
  cli/info_command.cpp
  cli/parse.cpp
  cli/progress.cpp
  cli/render_command.cpp)
set_target_properties(raycast_cli PROPERTIES OUTPUT_NAME raycast)
target_compile_options(raycast_cli PRIVATE ${RAYCAST_COMPILE_OPTIONS})
target_link_libraries(raycast_cli PRIVATE raycast raycast_viewer CLI11::CLI11 nlohmann_json::nlohmann_json TBB::tbb)

# The default scene: its JSON from scenes/, its mesh generated here (no data committed).
add_executable(make_default_mesh tools/make_default_mesh.cpp)
target_compile_options(make_default_mesh PRIVATE ${RAYCAST_COMPILE_OPTIONS})
target_link_libraries(make_default_mesh PRIVATE raycast)
set(RAYCAST_SCENE_DIR ${PROJECT_BINARY_DIR}/scenes)
add_custom_command(
  OUTPUT ${RAYCAST_SCENE_DIR}/torus-knot.stl ${RAYCAST_SCENE_DIR}/default.json
  COMMAND ${CMAKE_COMMAND} -E make_directory ${RAYCAST_SCENE_DIR}
  COMMAND make_default_mesh ${RAYCAST_SCENE_DIR}/torus-knot.stl
  COMMAND ${CMAKE_COMMAND} -E copy ${PROJECT_SOURCE_DIR}/scenes/default.json ${RAYCAST_SCENE_DIR}/default.json
  DEPENDS make_default_mesh ${PROJECT_SOURCE_DIR}/scenes/default.json
  COMMENT "Generating the default scene")
add_custom_target(default_scene ALL DEPENDS ${RAYCAST_SCENE_DIR}/torus-knot.stl ${RAYCAST_SCENE_DIR}/default.json)

include(GNUInstallDirs)
install(TARGETS raycast raycast_cli EXPORT raycastTargets)
install(DIRECTORY include/raycast DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${RAYCAST_SCENE_DIR}/default.json ${RAYCAST_SCENE_DIR}/torus-knot.stl
        DESTINATION ${CMAKE_INSTALL_DATADIR}/raycast/scenes)
install(EXPORT raycastTargets NAMESPACE raycast:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/raycast)

# The benchmark: Embree 3 is linked here only, as a comparison backend.
if(RAYCAST_BUILD_BENCH)
  # The ray queries side by side (no Embree needed).
  add_executable(raycast_queries_bench bench/ray_queries_bench.cpp)
  target_link_libraries(raycast_queries_bench PRIVATE raycast TBB::tbb)
  target_compile_options(raycast_queries_bench PRIVATE ${RAYCAST_COMPILE_OPTIONS})
  find_package(embree 3 QUIET)
  if(embree_FOUND)
    add_executable(raycast_bench bench/raycast_bench.cpp bench/bench_scenes.cpp bench/measure.cpp
                   bench/embree_scene.cpp bench/embree_render.cpp bench/embree_rays.cpp)
    target_link_libraries(raycast_bench PRIVATE raycast embree CLI11::CLI11 nlohmann_json::nlohmann_json TBB::tbb)
    target_compile_options(raycast_bench PRIVATE ${RAYCAST_COMPILE_OPTIONS})
  else()
    message(STATUS "Embree 3 not found: raycast_bench is not built")
  endif()
endif()

if(RAYCAST_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(RAYCAST_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(RAYCAST_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
