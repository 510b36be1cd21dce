// Registration of the `frame` subcommands. Each adds itself to the app and, when it runs,
// stores its exit code in `status` (0 ok, 2 bad input, 3 no overlap, 1 internal error).
#pragma once

#include <CLI/CLI.hpp>

namespace frame::cli {

struct Status {
  int exit_code = 0;
};

void register_commands(CLI::App& app, Status& status);

// One function a file; register_commands calls them all.
void add_merge_commands(CLI::App& app, Status& status);     // merge, describe
void add_simulate_command(CLI::App& app, Status& status);   // simulate (sim/)
void add_swarm_commands(CLI::App& app, Status& status);     // peers, results, export

}  // namespace frame::cli
