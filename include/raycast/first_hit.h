#pragma once
// The first hit of a ray over a whole scene (textbook step: first hit), exhaustively.

#include <optional>

#include <Eigen/Core>

#include "raycast/hit.h"
#include "raycast/ray.h"
#include "raycast/scene.h"

namespace raycast {

// A hit before its normal is known: enough to pick the nearest one.
struct PreliminaryHit {
  double t;
  int object;
  int triangle;  // -1 unless the object is a mesh
};

// Asks one object for its nearest hit with t >= min_t.
std::optional<PreliminaryHit> intersect_object(const Object& object, int object_index,
                                               const Ray& ray, double min_t);

// The unit surface normal of a preliminary hit: computed once, for the winner only.
Eigen::Vector3d surface_normal(const Scene& scene, const Ray& ray, const PreliminaryHit& hit);

// The nearest hit over all objects with t >= min_t, or nothing. It does no
// intersection maths itself: it asks each object and keeps the nearest; on
// equal t the lower object index wins. This is the exact reference path.
std::optional<Hit> first_hit(const Scene& scene, const Ray& ray, double min_t);

// Completes a preliminary hit into a full hit record.
Hit complete_hit(const Scene& scene, const Ray& ray, const PreliminaryHit& hit);

}  // namespace raycast
