// `frame`: the command-line tool. Each subcommand lives in its own file and registers
// itself here: merge/describe (cmd_merge.cpp), simulate (sim/), security (cmd_security.cpp).
// The swarm commands peers/results/export (cmd_swarm.cpp) and echo (cmd_echo.cpp) run in
// frame-net (frame_net_main.cpp), which `frame` execs for them: this program links no DDS
// library (daemon/network_program.hpp says why).
#include "core/common/memory_policy.hpp"
#include "daemon/commands.hpp"
#include "daemon/network_program.hpp"

#include <CLI/CLI.hpp>

namespace frame::cli {
void add_security_commands(CLI::App& app, Status& status);  // security init/add-robot (cmd_security.cpp)
}

int main(int argc, char** argv) {
  // frame-net inherits the start's environment, so it does not re-execute itself.
  frame::cli::start_frame_program(argv);
  if (argc > 1 && frame::cli::is_network_command(argv[1])) return frame::cli::exec_network_program(argv);
  frame::retain_freed_memory();  // a merge's buffers are reused, not faulted in again
  CLI::App app{frame::cli::kFrameAppDescription, "frame"};
  frame::cli::configure_frame_app(app);
  frame::cli::Status status;
  frame::cli::add_merge_commands(app, status);
  frame::cli::add_simulate_command(app, status);
  frame::cli::add_network_forwarders(app, status, argv);
  frame::cli::add_security_commands(app, status);
  return frame::cli::run_frame_app(app, status, argc, argv);
}
