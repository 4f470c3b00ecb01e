#pragma once
// The hit record of a first-hit query.

#include <Eigen/Core>

namespace raycast {

// What a ray hit first: which object, which triangle of it, where, and the surface normal there.
struct Hit {
  int object = -1;           // index into Scene::objects
  int triangle = -1;         // index of the triangle within a mesh; -1 for any other object
  double t = 0;              // ray parameter of the hit
  Eigen::Vector3d normal{0, 0, 0};  // unit surface normal, as the object defines it (never flipped)
};

}  // namespace raycast
