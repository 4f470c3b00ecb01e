#pragma once
// What every subcommand of `raycast` shares: how it is registered, its exit codes, and the
// error for a bad command line.

#include <filesystem>
#include <functional>
#include <stdexcept>

#include <CLI/CLI.hpp>

namespace raycast::cli {

inline constexpr int exit_bad_input = 1;         // bad scene, mesh or output
inline constexpr int exit_bad_command_line = 2;  // bad option or value

// A bad value on the command line: exit 2, with what() as the one-line message.
struct CommandLineError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A registered subcommand: its CLI11 parser and what runs it once it was parsed.
struct Subcommand {
  CLI::App* app;
  std::function<int()> run;
};

// The default scene, next to the binary (build tree) or in share/raycast (install);
// InputError when it is in neither place.
std::filesystem::path default_scene_path();

}  // namespace raycast::cli
