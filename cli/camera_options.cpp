#include "camera_options.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "command.h"
#include "parse.h"
#include "raycast/orbit.h"

namespace raycast::cli {

void add_camera_options(CLI::App& command, CameraOptions& options) {
  command.add_option("--eye", options.eye, "Camera position x,y,z (default: the scene's)");
  CLI::Option* look = command.add_option("--look", options.look, "View direction x,y,z (default: the scene's)");
  command.add_option("--look-at", options.look_at, "Point x,y,z to look at (instead of --look); the orbit's centre")
      ->excludes(look);
  command.add_option("--up", options.up, "Up direction x,y,z (default: the scene's); the orbit's axis");
  command.add_option("--focal-length", options.focal_length, "Distance from the eye to the image plane");
  command.add_option("--fov", options.fov, "Vertical field of view in degrees, 0 < fov < 180 (sets the image plane)");
  command.add_option("--orbit", options.orbit, "Render N views on a circle about the look-at point into DIR/0000 ...");
}

CameraOverrides parse_camera_options(const CameraOptions& options) {
  CameraOverrides overrides;
  if (!options.eye.empty()) overrides.eye = parse_vector3("--eye", options.eye);
  if (!options.look.empty()) {
    overrides.look = parse_vector3("--look", options.look);
    if (overrides.look->squaredNorm() == 0) throw CommandLineError("--look: must not be zero, got " + options.look);
  }
  if (!options.look_at.empty()) overrides.look_at = parse_vector3("--look-at", options.look_at);
  if (!options.up.empty()) {
    overrides.up = parse_vector3("--up", options.up);
    if (overrides.up->squaredNorm() == 0) throw CommandLineError("--up: must not be zero, got " + options.up);
  }
  if (!options.focal_length.empty()) overrides.focal_length = parse_positive_number("--focal-length", options.focal_length);
  if (!options.fov.empty()) {
    overrides.fov_degrees = parse_positive_number("--fov", options.fov);
    if (!(*overrides.fov_degrees < 180))
      throw CommandLineError("--fov: must be between 0 and 180 degrees, got " + options.fov);
  }
  if (!options.orbit.empty()) overrides.orbit = static_cast<int>(parse_positive_whole("--orbit", options.orbit, 10000));
  return overrides;
}

Camera apply_camera_overrides(const Camera& scene_camera, const CameraOverrides& overrides, int width_px,
                              int height_px) {
  Camera camera = scene_camera;
  if (overrides.eye) camera.eye = *overrides.eye;
  if (overrides.look || overrides.look_at || overrides.up) {
    Eigen::Vector3d look = overrides.look ? *overrides.look : Eigen::Vector3d(-scene_camera.w);
    if (overrides.look_at) {
      look = *overrides.look_at - camera.eye;
      if (!look.allFinite() || look.squaredNorm() == 0)
        throw CommandLineError("--look-at: must differ from the eye, got the eye itself");
    }
    const Eigen::Vector3d up = overrides.up ? *overrides.up : scene_camera.v;
    try {
      camera = make_camera(camera.eye, look, up, camera.focal_length, camera.width, camera.height);
    } catch (const std::invalid_argument&) {
      throw CommandLineError(std::string(overrides.up ? "--up" : "--look") +
                             ": the up direction must not be parallel to the view direction");
    }
  }
  if (overrides.focal_length) camera.focal_length = *overrides.focal_length;
  if (overrides.fov_degrees) {
    camera.height = 2 * camera.focal_length * std::tan(*overrides.fov_degrees * std::numbers::pi / 360);
    camera.width = camera.height * width_px / height_px;
  }
  return camera;
}

std::vector<Camera> views_of(const Scene& scene, const Camera& camera, const CameraOverrides& overrides) {
  if (overrides.orbit == 0) return {camera};
  const Eigen::Vector3d centre = overrides.look_at ? *overrides.look_at : default_orbit_centre(scene, camera);
  const Eigen::Vector3d axis = overrides.up ? *overrides.up : camera.v;
  return orbit_cameras(camera, centre, axis, overrides.orbit);
}

}  // namespace raycast::cli
