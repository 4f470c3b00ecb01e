#include "probe.h"

#include "raycast/first_hit.h"

namespace raycast::viewer {

namespace {

const char* object_type(const Object& object) {
  if (std::holds_alternative<Sphere>(object)) return "sphere";
  if (std::holds_alternative<Plane>(object)) return "plane";
  if (std::holds_alternative<Triangle>(object)) return "triangle";
  return "soup";
}

nlohmann::ordered_json vector_json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

nlohmann::ordered_json probe_pixel(const Scene& scene, const ProbeRequest& request) {
  const Camera camera = make_request_camera(request.camera);
  const Ray ray = viewing_ray(camera, request.row, request.col, request.width, request.height);
  const std::optional<Hit> hit = first_hit(scene, ray, 1.0);
  nlohmann::ordered_json out = {{"row", request.row}, {"col", request.col}, {"hit", hit.has_value()}};
  if (!hit) return out;
  out["object"] = hit->object;
  out["type"] = object_type(scene.objects[hit->object]);
  out["triangle"] = hit->triangle;
  out["t"] = hit->t;
  out["point"] = vector_json(point_at(ray, hit->t));
  out["normal"] = vector_json(hit->normal);
  return out;
}

}  // namespace raycast::viewer
