#pragma once
// `raycast info SCENE.json [--json]`: what a scene holds, object by object.

#include <CLI/CLI.hpp>

#include "command.h"

namespace raycast::cli {

// Adds the `info` subcommand and its options.
Subcommand add_info_command(CLI::App& app);

}  // namespace raycast::cli
