#pragma once
// `raycast render`: images (PNG, PPM) or float data (NPY, OpenEXR) of one view or an orbit.

#include <CLI/CLI.hpp>

#include "command.h"

namespace raycast::cli {

// Adds the `render` subcommand and its options.
Subcommand add_render_command(CLI::App& app);

}  // namespace raycast::cli
