#pragma once
// The viewer's HTTP server: its own page and four endpoints, nothing else.

#include <map>
#include <mutex>
#include <string>

#include "scene_watch.h"
#include "view.h"

// Last: through <resolv.h> it defines the macro _res, which Eigen's headers use as a name.
#include <httplib.h>

namespace raycast::viewer {

// Serves the page (built into the binary) and the endpoints
//   GET /api/status  the scene's version, camera, orbit pivot and last reload error (JSON)
//   GET /api/scene   the scene file's text as last loaded (for "save with this camera")
//   GET /api/frame   one pass through a camera: raw 8-bit pixels, the size in headers
//   GET /api/probe   the exact first hit of one pixel's viewing ray (JSON)
// Every other path is 404; every bad parameter 400 with a one-line message.
class Server {
 public:
  Server(const SceneWatch& watch, const ViewParams& params);

  // Binds to params.host and params.port (0: any free port) and returns the port.
  // Throws std::runtime_error when the address cannot be bound.
  int bind();

  // Serves until stop() (from any thread).
  void listen();

  // Makes listen() return.
  void stop();

 private:
  void route(const httplib::Request& request, httplib::Response& response);
  void serve_status(httplib::Response& response) const;
  void serve_frame(const httplib::Request& request, httplib::Response& response);
  void serve_probe(const httplib::Request& request, httplib::Response& response) const;
  bool newest_camera(const std::string& client, long long seq);
  bool allowed_host(const httplib::Request& request) const;

  const SceneWatch& watch_;
  ViewParams params_;
  int port_ = 0;
  httplib::Server http_;
  std::mutex render_mutex_;               // one frame at a time: each gets every core
  std::mutex clients_mutex_;
  std::map<std::string, long long> newest_seq_;  // client -> newest camera seen
};

}  // namespace raycast::viewer
