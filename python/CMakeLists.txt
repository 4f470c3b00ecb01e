# The Python extension module raycast._core (nanobind) and its type stub. It only
# converts and forwards: every query is the C++ library's.
find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

nanobind_add_module(raycast_python_module NB_STATIC
  src/module.cpp
  src/scene_binding.cpp
  src/camera_binding.cpp
  src/view_binding.cpp
  src/run_query.cpp
  src/checks.cpp
  src/output_cache.cpp)
set_target_properties(raycast_python_module PROPERTIES OUTPUT_NAME _core)
target_compile_options(raycast_python_module PRIVATE ${RAYCAST_COMPILE_OPTIONS})
target_link_libraries(raycast_python_module PRIVATE raycast TBB::tbb)

# The stub is generated from the module itself, so it never drifts from the bindings.
nanobind_add_stub(raycast_python_stub
  MODULE _core
  OUTPUT _core.pyi
  PYTHON_PATH $<TARGET_FILE_DIR:raycast_python_module>
  DEPENDS raycast_python_module)

install(TARGETS raycast_python_module LIBRARY DESTINATION raycast COMPONENT python)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/_core.pyi DESTINATION raycast COMPONENT python)
