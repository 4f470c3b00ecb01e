// The `raycast` command: a thin layer over the library. Each subcommand lives in its own
// file (render_command, info_command; the viewer's in viewer/); this file registers them,
// parses the command line, and turns errors into one line on stderr and an exit code:
// 0 success, 1 bad scene, mesh or output, 2 bad command line.

#include <iostream>
#include <new>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "command.h"
#include "info_command.h"
#include "raycast/error.h"
#include "raycast/version.h"
#include "render_command.h"
#include "viewer/view.h"

namespace {

using raycast::cli::exit_bad_command_line;
using raycast::cli::exit_bad_input;
using raycast::cli::Subcommand;

// `raycast view` (viewer/): the browser viewer.
Subcommand add_view_command(CLI::App& app) {
  static raycast::viewer::ViewParams params;
  CLI::App* view = raycast::viewer::add_view_command(app, params);
  return {view, [] {
            if (params.scene.empty()) params.scene = raycast::cli::default_scene_path();
            return raycast::viewer::run_view(params);
          }};
}

}  // namespace

int main(int argc, char** argv) {
  // The name is set here so that --help shows "raycast", not the path it was started from.
  CLI::App app{"raycast: casts one viewing ray per pixel into spheres, planes, triangles and "
               "triangle meshes, and writes id, depth and normal images or the float data behind them.",
               "raycast"};
  app.set_version_flag("--version", std::string("raycast ") + raycast::version);
  app.require_subcommand(1);

  // The subcommands. A new one is added here: a function that adds its CLI::App and
  // returns it with the function that runs it.
  const std::vector<Subcommand> subcommands = {
      raycast::cli::add_render_command(app),
      raycast::cli::add_info_command(app),
      add_view_command(app),
  };

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& help) {
    return app.exit(help);
  } catch (const CLI::CallForAllHelp& help) {
    return app.exit(help);
  } catch (const CLI::CallForVersion& version) {
    return app.exit(version);
  } catch (const CLI::ParseError& error) {
    std::cerr << "raycast: " << error.what() << " (see raycast --help)\n";
    return exit_bad_command_line;
  }

  try {
    for (const Subcommand& subcommand : subcommands)
      if (subcommand.app->parsed()) return subcommand.run();
    return exit_bad_command_line;
  } catch (const raycast::cli::CommandLineError& error) {
    std::cerr << "raycast: " << error.what() << '\n';
    return exit_bad_command_line;
  } catch (const raycast::InputError& error) {
    std::cerr << "raycast: " << error.what() << '\n';
    return exit_bad_input;
  } catch (const std::bad_alloc&) {
    std::cerr << "raycast: out of memory\n";
    return exit_bad_input;
  }
}
