// Embree 3 as the benchmark's comparison backend: the same viewing rays, the same
// pixel work, Embree's float kernels for triangles and a user geometry for spheres.

#include "embree_backend.h"

#include <atomic>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "raycast/camera.h"
#include "raycast/plane.h"

namespace raycast::bench {

struct EmbreeScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Sphere> spheres;                  // user geometry data, by sphere index
  std::vector<std::pair<Plane, int>> planes;     // tested beside Embree, in double
  std::atomic<long long> bytes{0};
};

namespace {

constexpr float float_infinity = std::numeric_limits<float>::infinity();

bool monitor_memory(void* user, ssize_t bytes, bool) {
  static_cast<EmbreeScene*>(user)->bytes += bytes;
  return true;
}

// A sphere's geometry user data: the sphere itself.
void sphere_bounds(const RTCBoundsFunctionArguments* args) {
  const auto* sphere = static_cast<const Sphere*>(args->geometryUserPtr);
  const float r = static_cast<float>(sphere->radius);
  args->bounds_o->lower_x = static_cast<float>(sphere->center.x()) - r;
  args->bounds_o->lower_y = static_cast<float>(sphere->center.y()) - r;
  args->bounds_o->lower_z = static_cast<float>(sphere->center.z()) - r;
  args->bounds_o->upper_x = static_cast<float>(sphere->center.x()) + r;
  args->bounds_o->upper_y = static_cast<float>(sphere->center.y()) + r;
  args->bounds_o->upper_z = static_cast<float>(sphere->center.z()) + r;
}

// Nearest root in [tnear, tfar] of each valid ray, in float like Embree's own kernels.
void sphere_intersect(const RTCIntersectFunctionNArguments* args) {
  const auto* sphere = static_cast<const Sphere*>(args->geometryUserPtr);
  RTCRayN* rays = RTCRayHitN_RayN(args->rayhit, args->N);
  RTCHitN* hits = RTCRayHitN_HitN(args->rayhit, args->N);
  const float cx = static_cast<float>(sphere->center.x()), cy = static_cast<float>(sphere->center.y()),
              cz = static_cast<float>(sphere->center.z()), r = static_cast<float>(sphere->radius);
  for (unsigned int i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    const unsigned N = args->N;
    const float ox = RTCRayN_org_x(rays, N, i) - cx, oy = RTCRayN_org_y(rays, N, i) - cy,
                oz = RTCRayN_org_z(rays, N, i) - cz;
    const float dx = RTCRayN_dir_x(rays, N, i), dy = RTCRayN_dir_y(rays, N, i), dz = RTCRayN_dir_z(rays, N, i);
    const float a = dx * dx + dy * dy + dz * dz;
    const float b = 2 * (dx * ox + dy * oy + dz * oz);
    const float c = ox * ox + oy * oy + oz * oz - r * r;
    const float discriminant = b * b - 4 * a * c;
    if (!(discriminant >= 0)) continue;
    const float root = std::sqrt(discriminant);
    const float t_near = (-b - root) / (2 * a), t_far = (-b + root) / (2 * a);
    const float tnear = RTCRayN_tnear(rays, N, i);
    float& tfar = RTCRayN_tfar(rays, N, i);
    const float t = t_near >= tnear ? t_near : t_far;
    if (!(t >= tnear && t < tfar)) continue;
    tfar = t;
    RTCHitN_Ng_x(hits, N, i) = ox + t * dx;
    RTCHitN_Ng_y(hits, N, i) = oy + t * dy;
    RTCHitN_Ng_z(hits, N, i) = oz + t * dz;
    RTCHitN_u(hits, N, i) = 0;
    RTCHitN_v(hits, N, i) = 0;
    RTCHitN_primID(hits, N, i) = args->primID;
    RTCHitN_geomID(hits, N, i) = args->geomID;
    RTCHitN_instID(hits, N, i, 0) = args->context->instID[0];
  }
}

void attach_mesh(EmbreeScene& e, const Mesh& mesh, unsigned id) {
  RTCGeometry geometry = rtcNewGeometry(e.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
  auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), mesh.triangles.size()));
  for (std::size_t k = 0; k < mesh.vertices.size(); ++k)
    for (int axis = 0; axis < 3; ++axis) vertices[3 * k + axis] = static_cast<float>(mesh.vertices[k][axis]);
  for (std::size_t k = 0; k < mesh.triangles.size(); ++k)
    for (int corner = 0; corner < 3; ++corner) indices[3 * k + corner] = static_cast<unsigned>(mesh.triangles[k][corner]);
  rtcSetGeometryBuildQuality(geometry, RTC_BUILD_QUALITY_HIGH);
  rtcCommitGeometry(geometry);
  rtcAttachGeometryByID(e.scene, geometry, id);
  rtcReleaseGeometry(geometry);
}

void attach_sphere(EmbreeScene& e, const Sphere* sphere, unsigned id) {
  RTCGeometry geometry = rtcNewGeometry(e.device, RTC_GEOMETRY_TYPE_USER);
  rtcSetGeometryUserPrimitiveCount(geometry, 1);
  rtcSetGeometryUserData(geometry, const_cast<Sphere*>(sphere));
  rtcSetGeometryBoundsFunction(geometry, sphere_bounds, nullptr);
  rtcSetGeometryIntersectFunction(geometry, sphere_intersect);
  rtcCommitGeometry(geometry);
  rtcAttachGeometryByID(e.scene, geometry, id);
  rtcReleaseGeometry(geometry);
}

// The pixel work shared by both modes: planes in double, then the colours.
struct PixelWriter {
  const Scene& scene;
  const EmbreeScene& embree;
  const RenderOptions& options;
  Images& images;

  void write(int i, int j, const Ray& ray, float t, unsigned geometry, const float normal[3]) const {
    int object = geometry == RTC_INVALID_GEOMETRY_ID ? -1 : static_cast<int>(geometry);
    double best_t = object < 0 ? std::numeric_limits<double>::infinity() : t;
    Eigen::Vector3d n(normal[0], normal[1], normal[2]);
    for (const auto& [plane, index] : embree.planes) {
      const auto plane_t = intersect_plane(plane, ray, 1.0);
      if (plane_t && (*plane_t < best_t || (*plane_t == best_t && index < object)))
        best_t = *plane_t, object = index, n = plane.normal;
    }
    if (object < 0) return;
    const std::size_t pixel = static_cast<std::size_t>(i) * options.width + j;
    const double length = n.norm();
    if (length > 0) n /= length;
    if (options.passes.id) std::ranges::copy(id_colour(object), &images.id.pixels[3 * pixel]);
    if (options.passes.depth)
      images.depth.pixels[pixel] = depth_grey(scene.camera.focal_length, best_t, ray.direction);
    if (options.passes.normal) std::ranges::copy(normal_colour(n), &images.normal.pixels[3 * pixel]);
  }
};

Image make_image(int width, int height, int channels) {
  Image image{width, height, channels, {}};
  image.pixels.assign(static_cast<std::size_t>(width) * height * channels, 0);
  return image;
}

}  // namespace

void EmbreeSceneDeleter::operator()(EmbreeScene* e) const {
  if (e->scene) rtcReleaseScene(e->scene);
  if (e->device) rtcReleaseDevice(e->device);
  delete e;
}

std::unique_ptr<EmbreeScene, EmbreeSceneDeleter> build_embree_scene(const Scene& scene, int threads) {
  std::unique_ptr<EmbreeScene, EmbreeSceneDeleter> e(new EmbreeScene);
  const std::string config = "threads=" + std::to_string(threads);
  e->device = rtcNewDevice(config.c_str());
  rtcSetDeviceMemoryMonitorFunction(e->device, monitor_memory, e.get());
  e->scene = rtcNewScene(e->device);
  rtcSetSceneBuildQuality(e->scene, RTC_BUILD_QUALITY_HIGH);
  e->spheres.reserve(scene.objects.size());
  for (std::size_t k = 0; k < scene.objects.size(); ++k) {
    const auto id = static_cast<unsigned>(k);
    std::visit(
        [&](const auto& shape) {
          using Shape = std::decay_t<decltype(shape)>;
          if constexpr (std::is_same_v<Shape, Plane>) {
            e->planes.emplace_back(shape, static_cast<int>(k));
          } else if constexpr (std::is_same_v<Shape, Sphere>) {
            e->spheres.push_back(shape);
            attach_sphere(*e, &e->spheres.back(), id);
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
  rtcCommitScene(e->scene);
  return e;
}

std::size_t embree_memory_bytes(const EmbreeScene& scene) { return static_cast<std::size_t>(scene.bytes.load()); }

Images render_embree(const Scene& scene, const EmbreeScene& embree, const RenderOptions& options,
                     EmbreeMode mode) {
  const int width = options.width, height = options.height;
  Images images;
  if (options.passes.id) images.id = make_image(width, height, 3);
  if (options.passes.depth) images.depth = make_image(width, height, 1);
  if (options.passes.normal) images.normal = make_image(width, height, 3);
  const PixelWriter writer{scene, embree, options, images};

  if (mode == EmbreeMode::single) {
    tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& rows) {
      RTCIntersectContext context;
      rtcInitIntersectContext(&context);
      for (int i = rows.begin(); i != rows.end(); ++i) {
        for (int j = 0; j < width; ++j) {
          const Ray ray = viewing_ray(scene.camera, i, j, width, height);
          RTCRayHit rayhit{};
          rayhit.ray.org_x = static_cast<float>(ray.origin.x());
          rayhit.ray.org_y = static_cast<float>(ray.origin.y());
          rayhit.ray.org_z = static_cast<float>(ray.origin.z());
          rayhit.ray.dir_x = static_cast<float>(ray.direction.x());
          rayhit.ray.dir_y = static_cast<float>(ray.direction.y());
          rayhit.ray.dir_z = static_cast<float>(ray.direction.z());
          rayhit.ray.tnear = 1.0f;
          rayhit.ray.tfar = float_infinity;
          rayhit.ray.mask = ~0u;
          rayhit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
          rayhit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
          rtcIntersect1(embree.scene, &context, &rayhit);
          const float normal[3] = {rayhit.hit.Ng_x, rayhit.hit.Ng_y, rayhit.hit.Ng_z};
          writer.write(i, j, ray, rayhit.ray.tfar, rayhit.hit.geomID, normal);
        }
      }
    });
    return images;
  }

  // 16-wide packets of 4 x 4 pixels.
  const int tile_rows = (height + 3) / 4, tile_columns = (width + 3) / 4;
  tbb::parallel_for(tbb::blocked_range<int>(0, tile_rows), [&](const tbb::blocked_range<int>& rows) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (int tile_row = rows.begin(); tile_row != rows.end(); ++tile_row) {
      for (int tile_column = 0; tile_column < tile_columns; ++tile_column) {
        alignas(64) RTCRayHit16 packet;
        alignas(64) int valid[16];
        Ray rays[16];
        for (int lane = 0; lane < 16; ++lane) {
          const int i = 4 * tile_row + lane / 4, j = 4 * tile_column + lane % 4;
          valid[lane] = i < height && j < width ? -1 : 0;
          rays[lane] = viewing_ray(scene.camera, std::min(i, height - 1), std::min(j, width - 1), width, height);
          packet.ray.org_x[lane] = static_cast<float>(rays[lane].origin.x());
          packet.ray.org_y[lane] = static_cast<float>(rays[lane].origin.y());
          packet.ray.org_z[lane] = static_cast<float>(rays[lane].origin.z());
          packet.ray.dir_x[lane] = static_cast<float>(rays[lane].direction.x());
          packet.ray.dir_y[lane] = static_cast<float>(rays[lane].direction.y());
          packet.ray.dir_z[lane] = static_cast<float>(rays[lane].direction.z());
          packet.ray.tnear[lane] = 1.0f;
          packet.ray.tfar[lane] = float_infinity;
          packet.ray.time[lane] = 0;
          packet.ray.mask[lane] = ~0u;
          packet.ray.id[lane] = 0;
          packet.ray.flags[lane] = 0;
          packet.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
          packet.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect16(valid, embree.scene, &context, &packet);
        for (int lane = 0; lane < 16; ++lane) {
          if (!valid[lane]) continue;
          const float normal[3] = {packet.hit.Ng_x[lane], packet.hit.Ng_y[lane], packet.hit.Ng_z[lane]};
          writer.write(4 * tile_row + lane / 4, 4 * tile_column + lane % 4, rays[lane], packet.ray.tfar[lane],
                       packet.hit.geomID[lane], normal);
        }
      }
    }
  });
  return images;
}

}  // namespace raycast::bench
