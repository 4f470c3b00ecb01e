#pragma once
// The camera options of `raycast render`: the scene's camera, overridden field by field,
// and the orbit about it.

#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Core>

#include "raycast/camera.h"
#include "raycast/scene.h"

namespace raycast::cli {

// The camera options as given (empty: not given).
struct CameraOptions {
  std::string eye, look, look_at, up, focal_length, fov, orbit;
};

// Adds --eye, --look, --look-at, --up, --focal-length, --fov and --orbit.
void add_camera_options(CLI::App& command, CameraOptions& options);

// The options read and checked (exit 2 on a bad value).
struct CameraOverrides {
  std::optional<Eigen::Vector3d> eye, look, look_at, up;
  std::optional<double> focal_length, fov_degrees;
  int orbit = 0;  // views; 0: no orbit
};

// Reads the options; throws CommandLineError naming the option on a bad value.
CameraOverrides parse_camera_options(const CameraOptions& options);

// The scene's camera with the overrides applied. When none of --look, --look-at and --up
// is given the scene's frame is kept bit for bit; otherwise the frame is built as the
// scene file builds it (make_camera) from the given look (--look, or --look-at minus the
// eye) and up, taking what is not given from the scene camera (look = -w, up = v).
// --focal-length alone keeps the image plane (a narrower or wider view); --fov sets the
// plane's height to 2 f tan(fov / 2) and its width to height * width_px / height_px.
// Throws CommandLineError when the view is impossible (look-at at the eye, up parallel).
Camera apply_camera_overrides(const Camera& scene_camera, const CameraOverrides& overrides, int width_px,
                              int height_px);

// The views to render: the camera alone, or the orbit's views (orbit.h) about the
// --look-at point (else default_orbit_centre) along --up (else the camera's v).
std::vector<Camera> views_of(const Scene& scene, const Camera& camera, const CameraOverrides& overrides);

}  // namespace raycast::cli
