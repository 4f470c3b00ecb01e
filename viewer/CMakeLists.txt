# The viewer (`raycast view`): a static library linked into the raycast command. Its page
# (assets/) is built into the binary through a header generated from the files.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(Threads REQUIRED)

set(RAYCAST_VIEWER_ASSETS
  "/=${CMAKE_CURRENT_SOURCE_DIR}/assets/index.html=text/html"
  "/viewer.css=${CMAKE_CURRENT_SOURCE_DIR}/assets/viewer.css=text/css"
  "/viewer.js=${CMAKE_CURRENT_SOURCE_DIR}/assets/viewer.js=text/javascript"
  "/camera.js=${CMAKE_CURRENT_SOURCE_DIR}/assets/camera.js=text/javascript")
set(RAYCAST_VIEWER_ASSET_FILES ${RAYCAST_VIEWER_ASSETS})
list(TRANSFORM RAYCAST_VIEWER_ASSET_FILES REPLACE "^[^=]*=([^=]*)=.*$" "\\1")
set(RAYCAST_VIEWER_ASSETS_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/viewer_assets.h)
add_custom_command(
  OUTPUT ${RAYCAST_VIEWER_ASSETS_HEADER}
  COMMAND ${CMAKE_COMMAND} "-DOUTPUT=${RAYCAST_VIEWER_ASSETS_HEADER}" "-DASSETS=${RAYCAST_VIEWER_ASSETS}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${RAYCAST_VIEWER_ASSET_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Building the viewer's page into a header"
  VERBATIM)

add_library(raycast_viewer STATIC
  probe.cpp
  requests.cpp
  scene_watch.cpp
  server.cpp
  view_command.cpp
  ${RAYCAST_VIEWER_ASSETS_HEADER})
target_include_directories(raycast_viewer
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..
  PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_options(raycast_viewer PRIVATE ${RAYCAST_COMPILE_OPTIONS})
target_link_libraries(raycast_viewer
  PUBLIC raycast CLI11::CLI11
  PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json Threads::Threads)
