#include "raycast/camera.h"

#include <Eigen/Geometry>
#include <stdexcept>

namespace raycast {

Camera make_camera(const Eigen::Vector3d& eye, const Eigen::Vector3d& look,
                   const Eigen::Vector3d& up, double focal_length, double width,
                   double height) {
  if (look.squaredNorm() == 0) throw std::invalid_argument("look must not be zero");
  Camera camera;
  camera.eye = eye;
  camera.w = -look.normalized();
  // Make up orthogonal to look; when they already are (every course scene) this is
  // just normalize(up), the course's own frame.
  const Eigen::Vector3d up_orthogonal = up - up.dot(camera.w) * camera.w;
  if (!(up_orthogonal.norm() > 1e-12 * up.norm()))
    throw std::invalid_argument("up must not be parallel to look");
  camera.v = up_orthogonal.normalized();
  camera.u = camera.v.cross(camera.w);
  camera.focal_length = focal_length;
  camera.width = width;
  camera.height = height;
  return camera;
}

Ray viewing_ray(const Camera& camera, int i, int j, int image_width, int image_height) {
  // Pixel centre on the image plane, in the camera's (u, v) coordinates.
  const double u_s = -camera.width / 2 + (camera.width / image_width) * (j + 0.5);
  const double v_s = camera.height / 2 - (camera.height / image_height) * (i + 0.5);
  return Ray{camera.eye, -camera.focal_length * camera.w + u_s * camera.u + v_s * camera.v};
}

}  // namespace raycast
