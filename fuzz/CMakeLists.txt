# libFuzzer targets (clang only). The whole project is built with
# -fsanitize=fuzzer-no-link,address,undefined by the "fuzz" preset; each target links libFuzzer.
foreach(target fuzz_scene_json fuzz_stl_binary fuzz_stl_ascii fuzz_obj fuzz_ply fuzz_gltf fuzz_render)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE raycast TBB::tbb)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
