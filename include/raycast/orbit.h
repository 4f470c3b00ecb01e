#pragma once
// Views on a circle about a point, for turntables and multi-view data sets. The
// command's --orbit N and the batch tool's {"orbit": N} both use these functions.

#include <vector>

#include <Eigen/Core>

#include "raycast/camera.h"
#include "raycast/scene.h"

namespace raycast {

// The count views of an orbit of the camera about the line through centre along up.
// Convention:
// - up is the orbit's axis (it need not be unit length, must be non-zero and finite):
//   view k is the whole camera (eye and frame) turned rigidly by the angle 2 pi k / count
//   about that line, counter-clockwise seen from the tip of up (the right-hand rule).
//   So every view keeps the eye's height along up above centre and its distance from
//   centre, and looks at centre if the first view does.
// - The circle starts at the camera itself: view 0 is the camera, bit for bit.
// - Focal length and image plane size are those of the camera.
// Throws std::invalid_argument when count <= 0 or up is zero or not finite.
std::vector<Camera> orbit_cameras(const Camera& camera, const Eigen::Vector3d& centre, const Eigen::Vector3d& up,
                                  int count);

// The point an orbit turns about when no look-at point is given (the camera only has a
// look direction): the point of the camera's view axis (eye - s w, s >= 0) nearest to the
// centre of the scene's bounded objects' box (spheres, triangles, meshes), but at least
// the focal length in front of the eye. With no bounded object, the box centre is the origin.
Eigen::Vector3d default_orbit_centre(const Scene& scene, const Camera& camera);

}  // namespace raycast
