#include "raycast/orbit.h"

#include <algorithm>
#include <numbers>
#include <stdexcept>

#include <Eigen/Geometry>

#include "raycast/mesh_info.h"

namespace raycast {

std::vector<Camera> orbit_cameras(const Camera& camera, const Eigen::Vector3d& centre, const Eigen::Vector3d& up,
                                  int count) {
  if (count <= 0) throw std::invalid_argument("an orbit needs at least one view");
  if (!up.allFinite() || up.squaredNorm() == 0) throw std::invalid_argument("the orbit axis must be finite and non-zero");
  const Eigen::Vector3d axis = up.normalized();
  std::vector<Camera> views{camera};
  for (int k = 1; k < count; ++k) {
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(2 * std::numbers::pi * k / count, axis).toRotationMatrix();
    Camera view = camera;
    view.eye = centre + turn * (camera.eye - centre);
    view.u = turn * camera.u;
    view.v = turn * camera.v;
    view.w = turn * camera.w;
    views.push_back(view);
  }
  return views;
}

Eigen::Vector3d default_orbit_centre(const Scene& scene, const Camera& camera) {
  const std::optional<Bounds> bounds = bounded_objects_bounds(scene);
  const Eigen::Vector3d target = bounds ? Eigen::Vector3d((bounds->lower + bounds->upper) / 2) : Eigen::Vector3d::Zero();
  const Eigen::Vector3d forward = -camera.w;
  const double along = std::max((target - camera.eye).dot(forward), camera.focal_length);
  return camera.eye + along * forward;
}

}  // namespace raycast
