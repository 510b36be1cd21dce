// frame-net: the swarm commands of `frame` (peers, results, export: cmd_swarm.cpp; echo:
// cmd_echo.cpp), the ones that join a running swarm over DDS. `frame` execs it with its own
// argv (daemon/network_program.hpp), so it parses, prints and exits as `frame` would: its
// app is named "frame" and its help and exit codes are the same.
#include "core/common/memory_policy.hpp"
#include "core/common/thread_policy.hpp"
#include "core/io/exit_codes.hpp"
#include "daemon/commands.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

int main(int argc, char** argv) {
  // The environment `frame` set before it exec'd this program; run directly, the same.
  frame::StartEnvironment start;
  start.heap_on_huge_pages = true;
  start.one_heap = true;
  frame::ensure_passive_wait(argv, start);
  frame::retain_freed_memory();
  CLI::App app{"FRAME: merges the 3D LiDAR maps of a team of robots, with no initial guess.", "frame"};
  app.set_version_flag("--version", std::string("frame ") + FRAME_VERSION);
  app.require_subcommand(1);
  app.footer(frame::exit_codes_help());
  spdlog::set_default_logger(spdlog::stderr_color_mt("frame"));
  frame::cli::Status status;
  frame::cli::add_swarm_commands(app, status);
  frame::cli::add_echo_command(app, status);
  for (CLI::App* sub : app.get_subcommands({})) sub->footer(frame::exit_codes_help());
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? frame::kExitOk : frame::kExitBadInput;
  }
  return status.exit_code;
}
