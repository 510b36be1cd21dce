// `frame`: the command-line tool. Each subcommand lives in its own file and registers
// itself here: merge/describe (cmd_merge.cpp), simulate (sim/), peers/results/export
// (cmd_swarm.cpp), echo (cmd_echo.cpp), security (cmd_security.cpp).
#include "core/common/memory_policy.hpp"
#include "core/common/thread_policy.hpp"
#include "core/io/exit_codes.hpp"
#include "daemon/commands.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <iostream>

namespace frame::cli {
void add_security_commands(CLI::App& app, Status& status);  // security init/add-robot (cmd_security.cpp)
}

int main(int argc, char** argv) {
  // Merges share the CPU with a SLAM: idle workers sleep. A run faults its heap in once.
  frame::StartEnvironment start;
  start.heap_on_huge_pages = true;
  frame::ensure_passive_wait(argv, start);
  frame::retain_freed_memory();      // a merge's buffers are reused, not faulted in again
  CLI::App app{"FRAME: merges the 3D LiDAR maps of a team of robots, with no initial guess.", "frame"};
  app.set_version_flag("--version", std::string("frame ") + FRAME_VERSION);
  app.require_subcommand(1);
  app.footer(frame::exit_codes_help());
  spdlog::set_default_logger(spdlog::stderr_color_mt("frame"));
  frame::cli::Status status;
  frame::cli::register_commands(app, status);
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
