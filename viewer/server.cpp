#include <chrono>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "probe.h"
#include "raycast/render.h"
#include "requests.h"
#include "viewer_assets.h"
// Last, for the reason given in server.h.
#include "server.h"

namespace raycast::viewer {

namespace {

// Pages never pipeline more than a few requests; 16 workers leave room for 8 clients and more.
constexpr std::size_t worker_threads = 16;
// No page sends more headers; a request with more is refused unread.
constexpr std::size_t max_headers = 64;
// Clients remembered for dropping stale cameras; past this the table starts afresh.
constexpr std::size_t max_clients = 1024;

void send_error(httplib::Response& response, int status, const std::string& message) {
  response.status = status;
  response.set_content("raycast view: " + message + "\n", "text/plain; charset=utf-8");
}

void refuse_parameters(const httplib::Request& request) {
  if (!request.params.empty())
    throw RequestError("'" + request.params.begin()->first.substr(0, 40) + "': unknown parameter");
}

}  // namespace

Server::Server(const SceneWatch& watch, const ViewParams& params) : watch_(watch), params_(params) {
  http_.new_task_queue = [] { return new httplib::ThreadPool(worker_threads); };
  http_.set_payload_max_length(1024);  // no endpoint takes a body
  http_.set_read_timeout(5, 0);
  http_.set_write_timeout(5, 0);
  http_.set_keep_alive_timeout(5);
  http_.set_default_headers({{"X-Content-Type-Options", "nosniff"},
                             {"Cache-Control", "no-store"},
                             {"Content-Security-Policy", "default-src 'self'; img-src 'self' blob: data:"},
                             {"Referrer-Policy", "no-referrer"}});
  http_.Get(".*", [this](const httplib::Request& request, httplib::Response& response) { route(request, response); });
  http_.set_error_handler([](const httplib::Request&, httplib::Response& response) {
    if (response.body.empty()) send_error(response, response.status, "HTTP " + std::to_string(response.status));
  });
  http_.set_exception_handler([](const httplib::Request&, httplib::Response& response, std::exception_ptr error) {
    try {
      std::rethrow_exception(error);
    } catch (const std::bad_alloc&) {
      send_error(response, 503, "out of memory");
    } catch (const std::exception& failure) {
      send_error(response, 500, failure.what());
    } catch (...) {
      send_error(response, 500, "internal error");
    }
  });
}

int Server::bind() {
  port_ = params_.port == 0 ? http_.bind_to_any_port(params_.host)
                            : (http_.bind_to_port(params_.host, params_.port) ? params_.port : -1);
  if (port_ <= 0)
    throw std::runtime_error("cannot listen on " + params_.host + ":" + std::to_string(params_.port) +
                             " (address in use or not this machine's)");
  return port_;
}

void Server::listen() { http_.listen_after_bind(); }

void Server::stop() { http_.stop(); }

bool Server::allowed_host(const httplib::Request& request) const {
  // Served on 127.0.0.1 only, a request naming another host comes through a name that
  // resolves here by accident or on purpose (DNS rebinding): refuse it.
  if (exposed(params_)) return true;
  const std::string host = request.get_header_value("Host");
  const std::string port = ":" + std::to_string(port_);
  return host == "127.0.0.1" + port || host == "localhost" + port;
}

void Server::route(const httplib::Request& request, httplib::Response& response) {
  if (request.headers.size() > max_headers)
    return send_error(response, 431, "more than " + std::to_string(max_headers) + " header fields");
  if ((request.has_header("Content-Length") && request.get_header_value("Content-Length") != "0") ||
      request.has_header("Transfer-Encoding"))
    return send_error(response, 400, "requests to the viewer carry no body");
  if (!allowed_host(request)) return send_error(response, 403, "Host header must be 127.0.0.1:PORT or localhost:PORT");
  try {
    if (request.path == "/api/frame") return serve_frame(request, response);
    if (request.path == "/api/probe") return serve_probe(request, response);
    refuse_parameters(request);
    if (request.path == "/api/status") return serve_status(response);
    if (request.path == "/api/scene") {
      response.set_content(watch_.status().scene->text, "application/json");
      return;
    }
    for (const Asset& asset : assets) {
      if (request.path == asset.path) {
        response.set_content(reinterpret_cast<const char*>(asset.data), asset.size, asset.content_type);
        return;
      }
    }
    send_error(response, 404, "not found (the viewer serves only its page and /api/...)");
  } catch (const RequestError& error) {
    send_error(response, 400, error.what());
  }
}

void Server::serve_status(httplib::Response& response) const {
  const SceneStatus status = watch_.status();
  const nlohmann::json text = nlohmann::json::parse(status.scene->text, nullptr, false);
  const nlohmann::ordered_json out = {
      {"scene", watch_.path().filename().string()},
      {"version", status.scene->version},
      {"attempts", status.attempts},
      {"error", status.error},
      {"objects", status.scene->scene.objects.size()},
      {"triangles", count_triangles(status.scene->scene)},
      {"camera", text.is_object() && text.contains("camera") ? text["camera"] : nlohmann::json()},
      {"pivot", {status.scene->pivot.x(), status.scene->pivot.y(), status.scene->pivot.z()}},
      {"width", params_.width},
      {"height", params_.height},
      {"max_pixels", params_.max_pixels},
  };
  response.set_content(out.dump(), "application/json");
}

bool Server::newest_camera(const std::string& client, long long seq) {
  std::lock_guard lock(clients_mutex_);
  if (newest_seq_.size() >= max_clients && !newest_seq_.contains(client)) newest_seq_.clear();
  long long& newest = newest_seq_[client];
  if (seq < newest) return false;
  newest = seq;
  return true;
}

void Server::serve_frame(const httplib::Request& request, httplib::Response& response) {
  const FrameRequest frame = parse_frame_request(request.params, params_.max_pixels);
  const Camera camera = make_request_camera(frame.camera);
  // A camera older than one this page has already sent is dropped, before and after waiting
  // for the renderer: while one frame renders, only the newest of the waiting ones is worth it.
  const auto stale = [&] {
    response.status = 204;
    response.set_header("X-Raycast-Stale", "1");
  };
  if (!newest_camera(frame.client, frame.seq)) return stale();
  std::lock_guard render_lock(render_mutex_);
  if (!newest_camera(frame.client, frame.seq)) return stale();

  const std::shared_ptr<const LoadedScene> loaded = watch_.status().scene;
  RenderOptions options;
  options.width = frame.width;
  options.height = frame.height;
  options.passes = {frame.pass == Pass::id, frame.pass == Pass::depth, frame.pass == Pass::normal};
  const auto start = std::chrono::steady_clock::now();
  Images images = render(loaded->scene, loaded->bvh, camera, options);
  const double render_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  Image& image = frame.pass == Pass::id ? images.id : frame.pass == Pass::depth ? images.depth : images.normal;

  response.set_header("X-Raycast-Width", std::to_string(image.width));
  response.set_header("X-Raycast-Height", std::to_string(image.height));
  response.set_header("X-Raycast-Channels", std::to_string(image.channels));
  response.set_header("X-Raycast-Render-Ms", std::to_string(render_ms));
  response.set_header("X-Raycast-Scene-Version", std::to_string(loaded->version));
  response.set_header("X-Raycast-Seq", std::to_string(frame.seq));
  response.set_content(reinterpret_cast<const char*>(image.pixels.data()), image.pixels.size(),
                       "application/octet-stream");
}

void Server::serve_probe(const httplib::Request& request, httplib::Response& response) const {
  const ProbeRequest probe = parse_probe_request(request.params, params_.max_pixels);
  const std::shared_ptr<const LoadedScene> loaded = watch_.status().scene;
  nlohmann::ordered_json out = probe_pixel(loaded->scene, probe);
  out["version"] = loaded->version;
  response.set_content(out.dump(), "application/json");
}

}  // namespace raycast::viewer
