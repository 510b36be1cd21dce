// Registration of the `frame` subcommands. Each adds itself to the app and, when it runs,
// stores its exit code in `status`: a frame::ExitCode (core/io/exit_codes.hpp).
#pragma once

#include "core/io/exit_codes.hpp"

#include <CLI/CLI.hpp>

namespace frame::cli {

struct Status {
  int exit_code = kExitOk;
};

void register_commands(CLI::App& app, Status& status);

// One function a file; register_commands calls them all.
void add_merge_commands(CLI::App& app, Status& status);     // merge, describe
void add_simulate_command(CLI::App& app, Status& status);   // simulate (sim/)
void add_swarm_commands(CLI::App& app, Status& status);     // peers, results, export

}  // namespace frame::cli
