#pragma once
// The viewer's request parameters, validated before anything is rendered.

#include <map>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "raycast/camera.h"

namespace raycast::viewer {

// A request the server refuses with 400; what() says which parameter and why.
struct RequestError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A request's query parameters, name to value (a name may repeat, which is refused).
using QueryParams = std::multimap<std::string, std::string>;

// Which image a frame shows.
enum class Pass { id, depth, normal };

// A camera as the scene file writes it, so that the page's camera is the file's bit for bit.
struct CameraFields {
  Eigen::Vector3d eye{0, 0, 0};
  Eigen::Vector3d look{0, 0, -1};
  Eigen::Vector3d up{0, 1, 0};
  double focal_length = 1;
  double plane_width = 1;   // the image plane's size in scene units ("width" in the file)
  double plane_height = 1;
};

// GET /api/frame: one pass of the scene through a camera.
struct FrameRequest {
  CameraFields camera;
  int width = 0;            // pixels
  int height = 0;
  Pass pass = Pass::id;
  std::string client;       // which page asked, so that its older cameras can be dropped
  long long seq = 0;        // the page's count of cameras; higher is newer
};

// GET /api/probe: what one pixel's viewing ray hits first.
struct ProbeRequest {
  CameraFields camera;
  int width = 0;
  int height = 0;
  int row = 0;              // from the top
  int col = 0;
};

// The camera the fields describe (make_camera). Throws RequestError when up is parallel to look.
Camera make_request_camera(const CameraFields& fields);

// Parses and checks /api/frame's parameters: every one present once, no other, numbers finite and
// within the library's coordinate bounds, width x height at most max_pixels. Throws RequestError.
FrameRequest parse_frame_request(const QueryParams& params, long long max_pixels);

// Parses and checks /api/probe's parameters (as parse_frame_request, plus the pixel inside the image).
ProbeRequest parse_probe_request(const QueryParams& params, long long max_pixels);

// The name of a pass as requests and the page write it.
const char* pass_name(Pass pass);

}  // namespace raycast::viewer
