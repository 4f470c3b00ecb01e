#pragma once
// `raycast view`: a local web server that ray casts a scene for a page in the browser.

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>

#include "raycast/limits.h"
#include "raycast/render.h"

namespace raycast::viewer {

// Everything `raycast view` is told.
struct ViewParams {
  std::filesystem::path scene;        // the scene file to show and watch
  std::string host = "127.0.0.1";     // the address to listen on
  int port = 8317;                    // 0: any free port
  int width = 640;                    // the page's first resolution
  int height = 360;
  long long max_pixels = 3840LL * 2160;  // the largest frame a request may ask for
  LoadLimits limits;
};

// Adds the `view` subcommand and its options to the command line; its values land in params.
CLI::App* add_view_command(CLI::App& app, ViewParams& params);

// Whether the server listens beyond this machine (any host but 127.0.0.1): then it warns, and
// requests may name any Host.
bool exposed(const ViewParams& params);

// Serves the viewer until SIGINT or SIGTERM. Prints the URL on stdout. Throws InputError
// when the scene cannot be loaded at start; a bad size or an address that cannot be
// bound is printed and returns 2.
int run_view(const ViewParams& params);

}  // namespace raycast::viewer
