// frame-net: the swarm commands of `frame` (peers, results, export: cmd_swarm.cpp; echo:
// cmd_echo.cpp), the ones that join a running swarm over DDS. `frame` execs it with its own
// argv (daemon/network_program.hpp), so it parses, prints and exits as `frame` would: its
// app is named "frame" and its help and exit codes are the same.
#include "core/common/memory_policy.hpp"
#include "daemon/commands.hpp"

#include <CLI/CLI.hpp>

int main(int argc, char** argv) {
  frame::cli::start_frame_program(argv);  // as `frame` set it before it exec'd this program
  frame::retain_freed_memory();
  CLI::App app{frame::cli::kFrameAppDescription, "frame"};
  frame::cli::configure_frame_app(app);
  frame::cli::Status status;
  frame::cli::add_swarm_commands(app, status);
  frame::cli::add_echo_command(app, status);
  return frame::cli::run_frame_app(app, status, argc, argv);
}
