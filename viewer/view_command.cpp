// `raycast view`: the command-line options and the serving loop around Server.

#include <atomic>
#include <chrono>
#include <csignal>
#include <iostream>
#include <thread>

#include <pthread.h>
#include <unistd.h>

#include "scene_watch.h"
#include "view.h"
// Last, for the reason given in server.h.
#include "server.h"

namespace raycast::viewer {

namespace {

// The exit code of a bad command line, as `raycast render` uses it.
constexpr int exit_bad_command_line = 2;

}  // namespace

bool exposed(const ViewParams& params) { return params.host != "127.0.0.1"; }

CLI::App* add_view_command(CLI::App& app, ViewParams& params) {
  CLI::App* view = app.add_subcommand("view", "Look around a scene in the browser: a local web server that ray casts "
                                              "each view, re-rendering when the scene file changes.");
  view->add_option("scene", params.scene, "Scene JSON file (default: the project's default scene)");
  view->add_option("--port", params.port, "Port to listen on; 0 picks a free one")
      ->check(CLI::Range(0, 65535))->capture_default_str();
  view->add_option("--host", params.host,
                   "Address to listen on; anything but 127.0.0.1 exposes the viewer to other machines")
      ->capture_default_str();
  view->add_option("-W,--width", params.width, "The page's first image width in pixels")
      ->check(CLI::PositiveNumber)->capture_default_str();
  view->add_option("-H,--height", params.height, "The page's first image height in pixels")
      ->check(CLI::PositiveNumber)->capture_default_str();
  view->add_option("--max-pixels", params.max_pixels, "Refuse frame requests with more pixels than this")
      ->check(CLI::PositiveNumber)->capture_default_str();
  return view;
}

int run_view(const ViewParams& params) {
  if (static_cast<long long>(params.width) * params.height > params.max_pixels) {
    std::cerr << "raycast: -W/-H: " << params.width << "x" << params.height << " exceeds --max-pixels "
              << params.max_pixels << '\n';
    return exit_bad_command_line;
  }
  // SIGINT and SIGTERM are taken by one waiting thread, not by a handler: stopping the
  // server is not async-signal-safe. They are blocked before any other thread starts.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  const SceneWatch watch(params.scene, params.limits);
  Server server(watch, params);
  int port = 0;
  try {
    port = server.bind();
  } catch (const std::runtime_error& error) {
    std::cerr << "raycast: --host/--port: " << error.what() << '\n';
    return exit_bad_command_line;
  }
  if (exposed(params))
    std::cerr << "raycast view: warning: listening on " << params.host
              << ": anyone who can reach this address can see the scene\n";
  std::cout << "raycast view: serving " << params.scene.string() << " at http://"
            << (params.host.find(':') != std::string::npos ? "[" + params.host + "]" : params.host) << ":" << port
            << "/ (Ctrl-C stops)" << std::endl;

  std::atomic<bool> stopping = false, stopped = false;
  std::thread stopper([&] {
    int signal = 0;
    sigwait(&stop_signals, &signal);
    stopping = true;
    // stop() does nothing to a server that is not listening yet, so it is repeated
    // until listen() has returned (a signal can come right after the URL is printed).
    while (!stopped) {
      server.stop();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  server.listen();
  stopped = true;
  // Should listen() fail on its own, the stopper is woken the way Ctrl-C would wake it.
  if (!stopping) kill(getpid(), SIGTERM);
  stopper.join();
  std::cout << "raycast view: stopped" << std::endl;
  return 0;
}

}  // namespace raycast::viewer
