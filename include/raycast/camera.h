#pragma once
// The perspective camera and its viewing rays (textbook step 1).

#include <Eigen/Core>

#include "raycast/ray.h"

namespace raycast {

// A perspective camera: eye, orthonormal frame (u right, v up, w backwards) and an
// image plane of width x height at focal_length in front of the eye.
struct Camera {
  Eigen::Vector3d eye{0, 0, 0};
  Eigen::Vector3d u{1, 0, 0};
  Eigen::Vector3d v{0, 1, 0};
  Eigen::Vector3d w{0, 0, 1};
  double focal_length = 1;
  double width = 1;
  double height = 1;
  // Where the image plane's centre lies off the view axis, in (u, v) units: 0 for the
  // course camera; a pinhole camera whose principal point is off centre (OpenCV's
  // cx, cy) sets it.
  double shift_u = 0;
  double shift_v = 0;
};

// Builds a camera from the scene file's fields: w = -normalize(look),
// v = normalize(up - (up.w) w), u = v x w. Throws std::invalid_argument when
// look is zero or up is parallel to it.
Camera make_camera(const Eigen::Vector3d& eye, const Eigen::Vector3d& look,
                   const Eigen::Vector3d& up, double focal_length, double width,
                   double height);

// The camera of OpenCV's and Open3D's pinhole model: intrinsics K (3 x 3, upper
// triangular, zero skew) and the world-to-camera transform [R | t] (camera x right,
// y down, z forward), for a width_px x height_px image whose pixel (row i, column j)
// has its centre at (j + 1/2, i + 1/2). Its focal length is 1, so a viewing ray's t
// is the hit's depth along the optical axis. Throws std::invalid_argument naming
// the argument when K or the transform cannot be such a camera.
Camera make_pinhole_camera(const Eigen::Matrix3d& intrinsics, const Eigen::Matrix4d& world_to_camera,
                           int width_px, int height_px);

// The viewing ray through the centre of pixel (row i from the top, column j) of a
// image_width x image_height image. Its direction is not normalized, so t = 1
// lies on the image plane. (With zero shifts these are the course's bits exactly:
// adding 0 changes no bit of -width/2 or height/2.)
Ray viewing_ray(const Camera& camera, int i, int j, int image_width, int image_height);

}  // namespace raycast
