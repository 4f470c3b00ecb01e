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

Camera make_pinhole_camera(const Eigen::Matrix3d& intrinsics, const Eigen::Matrix4d& world_to_camera,
                           int width_px, int height_px) {
  if (width_px <= 0 || height_px <= 0) throw std::invalid_argument("width_px, height_px: must be positive");
  if (!intrinsics.allFinite() || !world_to_camera.allFinite())
    throw std::invalid_argument("K, world_to_camera: must be finite");
  const double fx = intrinsics(0, 0), fy = intrinsics(1, 1), cx = intrinsics(0, 2), cy = intrinsics(1, 2);
  if (!(fx > 0 && fy > 0)) throw std::invalid_argument("K: focal lengths K[0,0] and K[1,1] must be positive");
  if (intrinsics(0, 1) != 0) throw std::invalid_argument("K: skew K[0,1] must be 0");
  if (intrinsics(1, 0) != 0 || intrinsics(2, 0) != 0 || intrinsics(2, 1) != 0 || intrinsics(2, 2) != 1)
    throw std::invalid_argument("K: must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]");
  const Eigen::Matrix3d rotation = world_to_camera.topLeftCorner<3, 3>();
  if (!(world_to_camera.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 0) &&
        (rotation * rotation.transpose()).isApprox(Eigen::Matrix3d::Identity(), 1e-9) && rotation.determinant() > 0))
    throw std::invalid_argument("world_to_camera: must be a rigid transform [[R, t], [0, 0, 0, 1]] with R a rotation");

  // The camera's axes in the world: x right, y down, z forward are the rows of R.
  // (+ 0.0 turns the negated zeros of an axis-aligned pose into plain zeros.)
  Camera camera;
  camera.eye = (-rotation.transpose() * world_to_camera.topRightCorner<3, 1>()).array() + 0.0;
  camera.u = rotation.row(0).transpose();
  camera.v = (-rotation.row(1).transpose()).array() + 0.0;
  camera.w = (-rotation.row(2).transpose()).array() + 0.0;
  // A pixel centre (j + 1/2, i + 1/2) maps to ((j + 1/2 - cx) / fx, (cy - i - 1/2) / fy)
  // on the plane at distance 1; the course camera's plane is centred, hence the shifts.
  camera.focal_length = 1;
  camera.width = width_px / fx;
  camera.height = height_px / fy;
  camera.shift_u = (width_px / 2.0 - cx) / fx;
  camera.shift_v = (cy - height_px / 2.0) / fy;
  return camera;
}

Ray viewing_ray(const Camera& camera, int i, int j, int image_width, int image_height) {
  // Pixel centre on the image plane, in the camera's (u, v) coordinates.
  const double u_s = (-camera.width / 2 + camera.shift_u) + (camera.width / image_width) * (j + 0.5);
  const double v_s = (camera.height / 2 + camera.shift_v) - (camera.height / image_height) * (i + 0.5);
  return Ray{camera.eye, -camera.focal_length * camera.w + u_s * camera.u + v_s * camera.v};
}

}  // namespace raycast
