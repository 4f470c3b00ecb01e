// raycast.Camera: the course's perspective camera and its viewing rays.

#include <charconv>
#include <stdexcept>
#include <string>

#include <nanobind/stl/array.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "arrays.h"
#include "bindings.h"
#include "checks.h"
#include "raycast/camera.h"
#include "run_query.h"

namespace raycast_python {

using namespace nb::literals;

namespace {

raycast::Camera make_checked_camera(const std::array<double, 3>& eye, const std::array<double, 3>& look,
                                    const std::array<double, 3>& up, double focal_length, double width,
                                    double height) {
  const Eigen::Vector3d eye_point = checked_vector(eye, "eye");
  const Eigen::Vector3d look_vector = checked_direction(look, "look");
  const Eigen::Vector3d up_vector = checked_direction(up, "up");
  checked_size(focal_length, "focal_length");
  checked_size(width, "width");
  checked_size(height, "height");
  try {
    return raycast::make_camera(eye_point, look_vector, up_vector, focal_length, width, height);
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("up: must not be parallel to look");
  }
}

// The shortest text that reads back as the same double, as Python's repr writes it.
std::string shortest(double x) {
  char text[32];
  const auto end = std::to_chars(text, text + sizeof text, x).ptr;
  return std::string(text, end);
}

std::string describe(const Eigen::Vector3d& v) {
  return "[" + shortest(v.x()) + ", " + shortest(v.y()) + ", " + shortest(v.z()) + "]";
}

}  // namespace

void bind_camera(nb::module_& m) {
  nb::class_<raycast::Camera>(m, "Camera",
      "The course's perspective camera: an eye, an orthonormal frame (u right, v up, w\n"
      "backwards) and an image plane of width x height (scene units) at focal_length in\n"
      "front of the eye. Its viewing rays are not normalised: t = 1 is the image plane.")
      .def("__init__",
           [](raycast::Camera* self, const std::array<double, 3>& eye, const std::array<double, 3>& look,
              const std::array<double, 3>& up, double focal_length, double width, double height) {
             new (self) raycast::Camera(make_checked_camera(eye, look, up, focal_length, width, height));
           },
           "eye"_a, "look"_a, "up"_a, "focal_length"_a, "width"_a, "height"_a,
           "The camera of a scene file's fields: w = -normalize(look), v = normalize(up - (up.w) w),\n"
           "u = v x w. Raises ValueError for non-finite values, non-positive sizes, a zero look or\n"
           "up, or up parallel to look.")
      .def_static("from_intrinsics",
           [](const std::array<std::array<double, 3>, 3>& intrinsics,
              const std::array<std::array<double, 4>, 4>& world_to_camera, int width_px, int height_px) {
             Eigen::Matrix3d k;
             Eigen::Matrix4d transform;
             for (int r = 0; r < 3; ++r)
               for (int c = 0; c < 3; ++c) k(r, c) = intrinsics[r][c];
             for (int r = 0; r < 4; ++r)
               for (int c = 0; c < 4; ++c) transform(r, c) = world_to_camera[r][c];
             return raycast::make_pinhole_camera(k, transform, width_px, height_px);
           },
           "K"_a, "world_to_camera"_a, "width_px"_a, "height_px"_a,
           "The camera of OpenCV's and Open3D's pinhole model: intrinsics K = [[fx, 0, cx],\n"
           "[0, fy, cy], [0, 0, 1]] and the 4 x 4 world-to-camera transform [[R, t], [0, 0, 0, 1]]\n"
           "(camera x right, y down, z forward), pixel centres at (j + 1/2, i + 1/2). Its focal\n"
           "length is 1, so a viewing ray's t is the depth along the optical axis (z in camera\n"
           "coordinates). Raises ValueError when K has skew or is not of that form, or the transform\n"
           "is not rigid.")
      .def_prop_ro("eye", [](const raycast::Camera& c) { return to_numpy(c.eye); }, nb::rv_policy::move, "The eye, a (3,) array.")
      .def_prop_ro("u", [](const raycast::Camera& c) { return to_numpy(c.u); }, nb::rv_policy::move, "Unit vector to the right of the image.")
      .def_prop_ro("v", [](const raycast::Camera& c) { return to_numpy(c.v); }, nb::rv_policy::move, "Unit vector up the image.")
      .def_prop_ro("w", [](const raycast::Camera& c) { return to_numpy(c.w); }, nb::rv_policy::move, "Unit vector backwards (the view is -w).")
      .def_prop_ro("look", [](const raycast::Camera& c) { return to_numpy(-c.w); }, nb::rv_policy::move, "Unit viewing direction, -w.")
      .def_prop_ro("up", [](const raycast::Camera& c) { return to_numpy(c.v); }, nb::rv_policy::move, "Unit up vector, v.")
      .def_ro("focal_length", &raycast::Camera::focal_length, "Distance from the eye to the image plane.")
      .def_ro("width", &raycast::Camera::width, "Width of the image plane, in scene units.")
      .def_ro("height", &raycast::Camera::height, "Height of the image plane, in scene units.")
      .def_ro("shift_u", &raycast::Camera::shift_u, "Offset of the image plane's centre along u (0 for the course camera).")
      .def_ro("shift_v", &raycast::Camera::shift_v, "Offset of the image plane's centre along v (0 for the course camera).")
      .def("ray_directions",
           [](const raycast::Camera& camera, int width_px, int height_px) {
             if (width_px <= 0 || height_px <= 0)
               throw std::invalid_argument("width_px, height_px: must be positive, got " + std::to_string(width_px) +
                                           " x " + std::to_string(height_px));
             const std::size_t w = width_px, h = height_px;
             std::vector<double> directions(h * w * 3);
             run_query(0, false, [&](const raycast::CancelFlag*) {
               tbb::parallel_for(tbb::blocked_range<std::size_t>(0, h), [&](const tbb::blocked_range<std::size_t>& rows) {
                 for (std::size_t i = rows.begin(); i != rows.end(); ++i)
                   for (std::size_t j = 0; j < w; ++j) {
                     const raycast::Ray ray = raycast::viewing_ray(camera, static_cast<int>(i), static_cast<int>(j),
                                                                   width_px, height_px);
                     for (int axis = 0; axis < 3; ++axis) directions[(i * w + j) * 3 + axis] = ray.direction[axis];
                   }
               });
             });
             return to_numpy(std::move(directions), {h, w, 3});
           },
           "width_px"_a, "height_px"_a,
           "The viewing directions of a width_px x height_px image, an (H, W, 3) float64 array: the\n"
           "course's pixel-centre rays, not normalised, the same bits as the C++ viewing_ray.")
      .def("__getstate__", [](const raycast::Camera& c) {
        return nb::make_tuple(to_numpy(c.eye), to_numpy(c.u), to_numpy(c.v), to_numpy(c.w), c.focal_length, c.width,
                              c.height, c.shift_u, c.shift_v);
      })
      .def("__setstate__", [](raycast::Camera& c, const std::tuple<std::array<double, 3>, std::array<double, 3>,
                                                                   std::array<double, 3>, std::array<double, 3>, double,
                                                                   double, double, double, double>& state) {
        const auto vector = [](const std::array<double, 3>& a) { return Eigen::Vector3d(a[0], a[1], a[2]); };
        new (&c) raycast::Camera{vector(std::get<0>(state)), vector(std::get<1>(state)), vector(std::get<2>(state)),
                                 vector(std::get<3>(state)), std::get<4>(state), std::get<5>(state),
                                 std::get<6>(state), std::get<7>(state), std::get<8>(state)};
      })
      .def("__repr__", [](const raycast::Camera& c) {
        return "Camera(eye=" + describe(c.eye) + ", look=" + describe(-c.w) + ", up=" + describe(c.v) +
               ", focal_length=" + shortest(c.focal_length) + ", width=" + shortest(c.width) +
               ", height=" + shortest(c.height) + ")";
      });
}

}  // namespace raycast_python
