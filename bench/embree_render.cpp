// Rendering through Embree: tiles of pixels over oneTBB, each tile traced as 4 x 4
// packets (or single rays, or one stream), float rays generated straight into what
// Embree reads, planes solved in float, and the pixel bytes written directly.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "embree_internal.h"

namespace raycast::bench {

namespace {

// The viewing rays in float: pixel (i, j) has direction corner + (j + 1/2) du + (i + 1/2) dv,
// the same vectors as raycast's viewing_ray, rounded once to float.
struct FloatCamera {
  float eye[3], corner[3], du[3], dv[3];
  float focal_length;

  FloatCamera(const Camera& camera, int width, int height) : focal_length(static_cast<float>(camera.focal_length)) {
    const Eigen::Vector3d corner_d =
        -camera.focal_length * camera.w - camera.width / 2 * camera.u + camera.height / 2 * camera.v;
    const Eigen::Vector3d du_d = camera.width / width * camera.u, dv_d = -camera.height / height * camera.v;
    for (int axis = 0; axis < 3; ++axis) {
      eye[axis] = static_cast<float>(camera.eye[axis]);
      corner[axis] = static_cast<float>(corner_d[axis]);
      du[axis] = static_cast<float>(du_d[axis]);
      dv[axis] = static_cast<float>(dv_d[axis]);
    }
  }

  float direction(int axis, int i, int j) const {
    return corner[axis] + (static_cast<float>(j) + 0.5f) * du[axis] + (static_cast<float>(i) + 0.5f) * dv[axis];
  }
};

std::uint8_t unit_byte(float value) { return static_cast<std::uint8_t>(std::clamp(255 * value, 0.0f, 255.0f)); }

// The images' bytes, written as raycast writes them (id colour, depth grey, normal colour).
struct PixelWriter {
  std::uint8_t* id;
  std::uint8_t* depth;
  std::uint8_t* normal;
  const std::array<std::uint8_t, 3>* colours;
  float focal_length;
  int width;

  void write(int i, int j, int object, float t, const float d[3], const float n[3]) const {
    const std::size_t pixel = static_cast<std::size_t>(i) * width + j;
    if (id) std::memcpy(id + 3 * pixel, colours[object].data(), 3);
    if (depth) depth[pixel] = unit_byte(std::min(1.0f, focal_length / (t * std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))));
    if (normal) {
      const float scale = 0.5f / std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      for (int axis = 0; axis < 3; ++axis) normal[3 * pixel + axis] = unit_byte(n[axis] * scale + 0.5f);
    }
  }
};

// One ray's planes: solved before Embree (their nearest t is the ray's tfar) or after.
struct PlaneHit {
  float t = float_infinity;
  int plane = -1;  // place in EmbreeScene::planes, -1 for none
};

// Embree's hit or the plane's, whichever is nearer (on equal t the lower object index),
// written as a pixel; nothing for a miss.
void finish(const EmbreeScene& e, EmbreePlanes when, const PixelWriter& writer, int i, int j, const float d[3],
            unsigned geometry, float t, const float ng[3], PlaneHit plane, const float origin[3]) {
  if (when == EmbreePlanes::after) nearest_plane(e.planes, origin, d, 1.0f, plane.t, plane.plane);
  const int plane_object = plane.plane < 0 ? -1 : e.planes[plane.plane].object;
  if (geometry != RTC_INVALID_GEOMETRY_ID && (t < plane.t || (t == plane.t && static_cast<int>(geometry) < plane_object))) {
    writer.write(i, j, static_cast<int>(geometry), t, d, ng);
  } else if (plane.plane >= 0) {
    writer.write(i, j, plane_object, plane.t, d, e.planes[plane.plane].normal);
  }
}

PlaneHit planes_first(const EmbreeScene& e, EmbreePlanes when, const float origin[3], const float d[3]) {
  PlaneHit plane;
  if (when == EmbreePlanes::before) nearest_plane(e.planes, origin, d, 1.0f, plane.t, plane.plane);
  return plane;
}

constexpr int packet_edge = 4;

// A 4 x 4 packet whose top-left pixel is (i0, j0), lane = 4 * row + column.
void trace_packet(const EmbreeScene& e, EmbreePlanes when, const FloatCamera& camera, const PixelWriter& writer, int width, int height,
                  int i0, int j0, RTCIntersectContext& context) {
  alignas(64) RTCRayHit16 packet;
  alignas(64) int valid[16];
  PlaneHit planes[16];
  for (int lane = 0; lane < 16; ++lane) {
    const int i = i0 + lane / packet_edge, j = j0 + lane % packet_edge;
    valid[lane] = i < height && j < width ? -1 : 0;
    packet.ray.org_x[lane] = camera.eye[0];
    packet.ray.org_y[lane] = camera.eye[1];
    packet.ray.org_z[lane] = camera.eye[2];
    packet.ray.dir_x[lane] = camera.direction(0, i, j);
    packet.ray.dir_y[lane] = camera.direction(1, i, j);
    packet.ray.dir_z[lane] = camera.direction(2, i, j);
    packet.ray.tnear[lane] = 1.0f;
    packet.ray.time[lane] = 0;
    packet.ray.mask[lane] = ~0u;
    packet.ray.id[lane] = 0;
    packet.ray.flags[lane] = 0;
    packet.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
    packet.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
    const float d[3] = {packet.ray.dir_x[lane], packet.ray.dir_y[lane], packet.ray.dir_z[lane]};
    planes[lane] = planes_first(e, when, camera.eye, d);
    packet.ray.tfar[lane] = planes[lane].t;
  }
  rtcIntersect16(valid, e.scene, &context, &packet);
  for (int lane = 0; lane < 16; ++lane) {
    if (!valid[lane]) continue;
    const float d[3] = {packet.ray.dir_x[lane], packet.ray.dir_y[lane], packet.ray.dir_z[lane]};
    const float ng[3] = {packet.hit.Ng_x[lane], packet.hit.Ng_y[lane], packet.hit.Ng_z[lane]};
    finish(e, when, writer, i0 + lane / packet_edge, j0 + lane % packet_edge, d, packet.hit.geomID[lane],
           packet.ray.tfar[lane], ng, planes[lane], camera.eye);
  }
}

void init_ray(RTCRayHit& r, const FloatCamera& camera, int i, int j, float tfar) {
  r.ray.org_x = camera.eye[0], r.ray.org_y = camera.eye[1], r.ray.org_z = camera.eye[2];
  r.ray.dir_x = camera.direction(0, i, j), r.ray.dir_y = camera.direction(1, i, j), r.ray.dir_z = camera.direction(2, i, j);
  r.ray.tnear = 1.0f;
  r.ray.tfar = tfar;
  r.ray.time = 0;
  r.ray.mask = ~0u;
  r.ray.id = 0;
  r.ray.flags = 0;
  r.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  r.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
}

void finish_ray(const EmbreeScene& e, EmbreePlanes when, const FloatCamera& camera, const PixelWriter& writer, int i, int j,
                const RTCRayHit& r, PlaneHit plane) {
  const float d[3] = {r.ray.dir_x, r.ray.dir_y, r.ray.dir_z};
  const float ng[3] = {r.hit.Ng_x, r.hit.Ng_y, r.hit.Ng_z};
  finish(e, when, writer, i, j, d, r.hit.geomID, r.ray.tfar, ng, plane, camera.eye);
}

// The tile's pixels one ray at a time.
void trace_single(const EmbreeScene& e, EmbreePlanes when, const FloatCamera& camera, const PixelWriter& writer, int width, int height,
                  int i0, int j0, int tile, RTCIntersectContext& context) {
  for (int i = i0; i < std::min(i0 + tile, height); ++i)
    for (int j = j0; j < std::min(j0 + tile, width); ++j) {
      RTCRayHit r;
      const float d[3] = {camera.direction(0, i, j), camera.direction(1, i, j), camera.direction(2, i, j)};
      const PlaneHit plane = planes_first(e, when, camera.eye, d);
      init_ray(r, camera, i, j, plane.t);
      rtcIntersect1(e.scene, &context, &r);
      finish_ray(e, when, camera, writer, i, j, r, plane);
    }
}

// The whole tile as one stream, its rays in 4 x 4 blocks so that Embree's packets of
// consecutive rays are square.
void trace_stream(const EmbreeScene& e, EmbreePlanes when, const FloatCamera& camera, const PixelWriter& writer, int width, int height,
                  int i0, int j0, int tile, RTCIntersectContext& context) {
  RTCRayHit rays[16 * 16];
  PlaneHit planes[16 * 16];
  int rows[16 * 16], columns[16 * 16];
  unsigned n = 0;
  for (int bi = i0; bi < std::min(i0 + tile, height); bi += packet_edge)
    for (int bj = j0; bj < std::min(j0 + tile, width); bj += packet_edge)
      for (int i = bi; i < std::min(bi + packet_edge, height); ++i)
        for (int j = bj; j < std::min(bj + packet_edge, width); ++j) {
          const float d[3] = {camera.direction(0, i, j), camera.direction(1, i, j), camera.direction(2, i, j)};
          planes[n] = planes_first(e, when, camera.eye, d);
          init_ray(rays[n], camera, i, j, planes[n].t);
          rows[n] = i, columns[n] = j;
          ++n;
        }
  rtcIntersect1M(e.scene, &context, rays, n, sizeof(RTCRayHit));
  for (unsigned k = 0; k < n; ++k) finish_ray(e, when, camera, writer, rows[k], columns[k], rays[k], planes[k]);
}

Image make_image(int width, int height, int channels) {
  Image image{width, height, channels, {}};
  image.pixels.assign(static_cast<std::size_t>(width) * height * channels, 0);
  return image;
}

}  // namespace

const char* mode_name(EmbreeMode mode) {
  switch (mode) {
    case EmbreeMode::single: return "rtcIntersect1";
    case EmbreeMode::packet16_incoherent: return "rtcIntersect16 incoherent";
    case EmbreeMode::packet16_coherent: return "rtcIntersect16 coherent";
    case EmbreeMode::stream_coherent: return "rtcIntersect1M coherent";
  }
  return "?";
}

std::string trace_name(const EmbreeTrace& trace) {
  const std::string tile = std::to_string(trace.tile);
  return std::string(mode_name(trace.mode)) + ", " + tile + "x" + tile + " tiles, planes " +
         (trace.planes == EmbreePlanes::before ? "before" : "after");
}

Images render_embree(const EmbreeScene& e, const Camera& camera, const RenderOptions& options,
                     const EmbreeTrace& trace) {
  const int width = options.width, height = options.height, tile = trace.tile;
  const EmbreeMode mode = trace.mode;
  const EmbreePlanes when = trace.planes;
  Images images;
  if (options.passes.id) images.id = make_image(width, height, 3);
  if (options.passes.depth) images.depth = make_image(width, height, 1);
  if (options.passes.normal) images.normal = make_image(width, height, 3);
  const FloatCamera rays(camera, width, height);
  const PixelWriter writer{options.passes.id ? images.id.pixels.data() : nullptr,
                           options.passes.depth ? images.depth.pixels.data() : nullptr,
                           options.passes.normal ? images.normal.pixels.data() : nullptr,
                           e.id_colours.data(), rays.focal_length, width};
  const int tiles_across = (width + tile - 1) / tile, tiles_down = (height + tile - 1) / tile;
  tbb::parallel_for(tbb::blocked_range<int>(0, tiles_across * tiles_down), [&](const tbb::blocked_range<int>& range) {
    const FlushDenormals flush;
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    // Primary rays are coherent; the flag is what lets Embree trace them as such.
    if (mode != EmbreeMode::packet16_incoherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    for (int t = range.begin(); t != range.end(); ++t) {
      const int i0 = t / tiles_across * tile, j0 = t % tiles_across * tile;
      if (mode == EmbreeMode::single) {
        trace_single(e, when, rays, writer, width, height, i0, j0, tile, context);
      } else if (mode == EmbreeMode::stream_coherent) {
        trace_stream(e, when, rays, writer, width, height, i0, j0, tile, context);
      } else {
        for (int i = i0; i < std::min(i0 + tile, height); i += packet_edge)
          for (int j = j0; j < std::min(j0 + tile, width); j += packet_edge)
            trace_packet(e, when, rays, writer, width, height, i, j, context);
      }
    }
  });
  return images;
}

}  // namespace raycast::bench
