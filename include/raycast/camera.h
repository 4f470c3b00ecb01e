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
};

// Builds a camera from the scene file's fields: w = -normalize(look),
// v = normalize(up - (up.w) w), u = v x w. Throws std::invalid_argument when
// look is zero or up is parallel to it.
Camera make_camera(const Eigen::Vector3d& eye, const Eigen::Vector3d& look,
                   const Eigen::Vector3d& up, double focal_length, double width,
                   double height);

// The viewing ray through the centre of pixel (row i from the top, column j) of a
// image_width x image_height image. Its direction is not normalized, so t = 1
// lies on the image plane.
Ray viewing_ray(const Camera& camera, int i, int j, int image_width, int image_height);

}  // namespace raycast
