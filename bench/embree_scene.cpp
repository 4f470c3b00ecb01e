// The Embree side's scene: device, geometry (triangles from raycast's meshes or read
// straight from binary STL files, spheres as user geometry or round points), build.

#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "embree_internal.h"

namespace raycast::bench {

namespace {

bool monitor_memory(void* user, ssize_t bytes, bool) {
  static_cast<EmbreeScene*>(user)->bytes += bytes;
  return true;
}

// Sphere k of the user geometry: spheres[4k .. 4k + 3] = centre, radius.
const float* user_sphere(const void* user, unsigned primitive) {
  return static_cast<const float*>(user) + 4 * primitive;
}

void sphere_bounds(const RTCBoundsFunctionArguments* args) {
  const float* s = user_sphere(args->geometryUserPtr, args->primID);
  args->bounds_o->lower_x = s[0] - s[3], args->bounds_o->upper_x = s[0] + s[3];
  args->bounds_o->lower_y = s[1] - s[3], args->bounds_o->upper_y = s[1] + s[3];
  args->bounds_o->lower_z = s[2] - s[3], args->bounds_o->upper_z = s[2] + s[3];
}

// The nearest root in [tnear, tfar] of each valid ray, in float. The roots come
// from the ray's closest approach to the centre (as Embree's own sphere kernel
// computes them), which keeps a small, far sphere round.
void sphere_intersect(const RTCIntersectFunctionNArguments* args) {
  const float* s = user_sphere(args->geometryUserPtr, args->primID);
  RTCRayN* rays = RTCRayHitN_RayN(args->rayhit, args->N);
  RTCHitN* hits = RTCRayHitN_HitN(args->rayhit, args->N);
  const unsigned n = args->N;
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] != -1) continue;
    const float ox = RTCRayN_org_x(rays, n, i), oy = RTCRayN_org_y(rays, n, i), oz = RTCRayN_org_z(rays, n, i);
    const float dx = RTCRayN_dir_x(rays, n, i), dy = RTCRayN_dir_y(rays, n, i), dz = RTCRayN_dir_z(rays, n, i);
    const float a = dx * dx + dy * dy + dz * dz;
    const float along = ((s[0] - ox) * dx + (s[1] - oy) * dy + (s[2] - oz) * dz) / a;
    const float px = ox + along * dx - s[0], py = oy + along * dy - s[1], pz = oz + along * dz - s[2];
    const float remaining = s[3] * s[3] - (px * px + py * py + pz * pz);
    if (!(remaining >= 0)) continue;
    const float half = std::sqrt(remaining / a);
    const float tnear = RTCRayN_tnear(rays, n, i);
    float& tfar = RTCRayN_tfar(rays, n, i);
    const float t = along - half >= tnear ? along - half : along + half;
    if (!(t >= tnear && t <= tfar)) continue;
    tfar = t;
    RTCHitN_Ng_x(hits, n, i) = ox + t * dx - s[0];
    RTCHitN_Ng_y(hits, n, i) = oy + t * dy - s[1];
    RTCHitN_Ng_z(hits, n, i) = oz + t * dz - s[2];
    RTCHitN_u(hits, n, i) = 0;
    RTCHitN_v(hits, n, i) = 0;
    RTCHitN_primID(hits, n, i) = args->primID;
    RTCHitN_geomID(hits, n, i) = args->geomID;
    RTCHitN_instID(hits, n, i, 0) = args->context->instID[0];
  }
}

void attach(EmbreeScene& e, RTCGeometry geometry, unsigned id) {
  rtcSetGeometryBuildQuality(geometry, e.settings.quality);
  rtcCommitGeometry(geometry);
  rtcAttachGeometryByID(e.scene, geometry, id);
  rtcReleaseGeometry(geometry);
}

// A triangle geometry with room for the given vertices and triangles.
RTCGeometry new_triangles(EmbreeScene& e, std::size_t vertices, std::size_t triangles, float*& vertex_data,
                          unsigned*& index_data) {
  RTCGeometry geometry = rtcNewGeometry(e.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  vertex_data = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                             3 * sizeof(float), vertices));
  index_data = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), triangles));
  return geometry;
}

void attach_mesh(EmbreeScene& e, const Mesh& mesh, unsigned id) {
  float* vertices = nullptr;
  unsigned* indices = nullptr;
  RTCGeometry geometry = new_triangles(e, mesh.vertices.size(), mesh.triangles.size(), vertices, indices);
  for (std::size_t k = 0; k < mesh.vertices.size(); ++k)
    for (int axis = 0; axis < 3; ++axis) vertices[3 * k + axis] = static_cast<float>(mesh.vertices[k][axis]);
  for (std::size_t k = 0; k < mesh.triangles.size(); ++k)
    for (int corner = 0; corner < 3; ++corner) indices[3 * k + corner] = static_cast<unsigned>(mesh.triangles[k][corner]);
  attach(e, geometry, id);
}

// What an Embree user writes to read a binary STL: the header's count checked against
// the file's size, then the records in 1 MB chunks, straight into Embree's buffers,
// every corner its own vertex (as raycast's reader makes them).
void attach_stl(EmbreeScene& e, const std::filesystem::path& path, unsigned id) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (!file) throw std::runtime_error(path.string() + ": cannot be read");
  const auto fail = [&](const char* problem) {
    std::fclose(file);
    throw std::runtime_error(path.string() + ": " + problem);
  };
  char header[84];
  if (std::fread(header, 1, sizeof header, file) != sizeof header) fail("too short for a binary STL");
  std::uint32_t count = 0;
  std::memcpy(&count, header + 80, sizeof count);
  const std::uintmax_t size = std::filesystem::file_size(path);
  if (size != 84 + 50 * std::uintmax_t{count}) fail("not a binary STL of the size its header says");
  float* vertices = nullptr;
  unsigned* indices = nullptr;
  RTCGeometry geometry = new_triangles(e, 3 * std::size_t{count}, count, vertices, indices);
  constexpr std::size_t chunk = 20'000;
  std::vector<char> records(50 * chunk);
  for (std::size_t first = 0; first < count; first += chunk) {
    const std::size_t n = std::min<std::size_t>(chunk, count - first);
    if (std::fread(records.data(), 50, n, file) != n) {
      rtcReleaseGeometry(geometry);
      fail("read failed");
    }
    for (std::size_t k = 0; k < n; ++k) {
      std::memcpy(vertices + 9 * (first + k), records.data() + 50 * k + 12, 9 * sizeof(float));
      for (int corner = 0; corner < 3; ++corner)
        indices[3 * (first + k) + corner] = static_cast<unsigned>(3 * (first + k) + corner);
    }
  }
  std::fclose(file);
  attach(e, geometry, id);
}

void attach_user_sphere(EmbreeScene& e, std::size_t index, unsigned id) {
  RTCGeometry geometry = rtcNewGeometry(e.device, RTC_GEOMETRY_TYPE_USER);
  rtcSetGeometryUserPrimitiveCount(geometry, 1);
  // The user pointer must stay put: e.spheres is sized for every sphere before any is attached.
  rtcSetGeometryUserData(geometry, e.spheres.data() + 4 * index);
  rtcSetGeometryBoundsFunction(geometry, sphere_bounds, nullptr);
  rtcSetGeometryIntersectFunction(geometry, sphere_intersect);
  attach(e, geometry, id);
}

void attach_round_point(EmbreeScene& e, const Sphere& sphere, unsigned id) {
  RTCGeometry geometry = rtcNewGeometry(e.device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
  auto* point = static_cast<float*>(
      rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
  for (int axis = 0; axis < 3; ++axis) point[axis] = static_cast<float>(sphere.center[axis]);
  point[3] = static_cast<float>(sphere.radius);
  attach(e, geometry, id);
}

}  // namespace

void EmbreeSceneDeleter::operator()(EmbreeScene* e) const {
  if (e->scene) rtcReleaseScene(e->scene);
  if (e->device) rtcReleaseDevice(e->device);
  delete e;
}

EmbreeScenePtr make_embree_scene(const Scene& scene, const EmbreeSettings& settings,
                                 const std::vector<std::filesystem::path>& mesh_files) {
  EmbreeScenePtr e(new EmbreeScene);
  e->settings = settings;
  std::string config = "threads=" + std::to_string(settings.threads);
  if (!settings.device_config.empty()) config += "," + settings.device_config;
  e->device = rtcNewDevice(config.c_str());
  if (!e->device) throw std::runtime_error("rtcNewDevice(\"" + config + "\") failed");
  rtcSetDeviceMemoryMonitorFunction(e->device, monitor_memory, e.get());
  e->scene = rtcNewScene(e->device);
  rtcSetSceneBuildQuality(e->scene, settings.quality);

  std::size_t sphere_count = 0;
  for (const Object& object : scene.objects) sphere_count += std::holds_alternative<Sphere>(object);
  e->spheres.reserve(4 * sphere_count);
  for (std::size_t k = 0; k < scene.objects.size(); ++k) {
    const auto id = static_cast<unsigned>(k);
    e->id_colours.push_back(id_colour(static_cast<int>(k)));
    if (k < mesh_files.size() && !mesh_files[k].empty()) {
      attach_stl(*e, mesh_files[k], id);
      continue;
    }
    std::visit(
        [&](const auto& shape) {
          using Shape = std::decay_t<decltype(shape)>;
          if constexpr (std::is_same_v<Shape, Plane>) {
            const Eigen::Vector3d unit = shape.normal.normalized();
            FloatPlane plane{};
            for (int axis = 0; axis < 3; ++axis)
              plane.point[axis] = static_cast<float>(shape.point[axis]), plane.normal[axis] = static_cast<float>(unit[axis]);
            plane.object = static_cast<int>(k);
            e->planes.push_back(plane);
          } else if constexpr (std::is_same_v<Shape, Sphere>) {
            if (settings.spheres == EmbreeSpheres::round_points) {
              attach_round_point(*e, shape, id);
              return;
            }
            for (int axis = 0; axis < 3; ++axis) e->spheres.push_back(static_cast<float>(shape.center[axis]));
            e->spheres.push_back(static_cast<float>(shape.radius));
            attach_user_sphere(*e, e->spheres.size() / 4 - 1, id);
          } else if constexpr (std::is_same_v<Shape, Triangle>) {
            Mesh mesh;
            mesh.vertices = {shape.corners[0], shape.corners[1], shape.corners[2]};
            mesh.triangles = {{0, 1, 2}};
            attach_mesh(*e, mesh, id);
          } else {
            attach_mesh(*e, shape, id);
          }
        },
        scene.objects[k]);
  }
  return e;
}

void commit_embree_scene(EmbreeScene& e) {
  const FlushDenormals mode;
  rtcCommitScene(e.scene);
}

std::size_t embree_memory_bytes(const EmbreeScene& scene) { return static_cast<std::size_t>(scene.bytes.load()); }

}  // namespace raycast::bench
