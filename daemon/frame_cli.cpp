// `frame`: the command-line tool. Each subcommand lives in its own file and registers
// itself here: merge/describe (cmd_merge.cpp), simulate (sim/), security (cmd_security.cpp).
// The swarm commands peers/results/export (cmd_swarm.cpp) and echo (cmd_echo.cpp) run in
// frame-net (frame_net_main.cpp), which `frame` execs for them: this program links no DDS
// library (daemon/network_program.hpp says why).
#include "core/common/memory_policy.hpp"
#include "core/common/thread_policy.hpp"
#include "core/io/exit_codes.hpp"
#include "daemon/commands.hpp"
#include "daemon/network_program.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <iostream>

namespace frame::cli {
void add_security_commands(CLI::App& app, Status& status);  // security init/add-robot (cmd_security.cpp)
}

int main(int argc, char** argv) {
  // Merges share the CPU with a SLAM: idle workers sleep. A run faults its one heap in once.
  // frame-net inherits both variables, so it does not re-execute itself.
  frame::StartEnvironment start;
  start.heap_on_huge_pages = true;
  start.one_heap = true;
  frame::ensure_passive_wait(argv, start);
  if (argc > 1 && frame::cli::is_network_command(argv[1])) return frame::cli::exec_network_program(argv);
  frame::retain_freed_memory();      // a merge's buffers are reused, not faulted in again
  CLI::App app{"FRAME: merges the 3D LiDAR maps of a team of robots, with no initial guess.", "frame"};
  app.set_version_flag("--version", std::string("frame ") + FRAME_VERSION);
  app.require_subcommand(1);
  app.footer(frame::exit_codes_help());
  spdlog::set_default_logger(spdlog::stderr_color_mt("frame"));
  frame::cli::Status status;
  frame::cli::add_merge_commands(app, status);
  frame::cli::add_simulate_command(app, status);
  frame::cli::add_network_forwarders(app, status, argv);
  frame::cli::add_security_commands(app, status);
  // Every subcommand's --help (and so frame(1)) lists the exit codes.
  for (CLI::App* sub : app.get_subcommands({})) sub->footer(frame::exit_codes_help());
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 prints help/version as a "success" error; bad options are bad input.
    const int rc = app.exit(e);
    return rc == 0 ? frame::kExitOk : frame::kExitBadInput;
  }
  return status.exit_code;
}
