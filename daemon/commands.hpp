// Registration of the `frame` subcommands. Each adds itself to the app and, when it runs,
// stores its exit code in `status`: a frame::ExitCode (core/io/exit_codes.hpp).
#pragma once

#include "core/io/exit_codes.hpp"
#include "transport/transport.hpp"

#include <CLI/CLI.hpp>

#include <string>

namespace frame::cli {

struct Status {
  int exit_code = kExitOk;
};

// The start, app and parse that `frame` (frame_cli.cpp) and frame-net (frame_net_main.cpp)
// share, so that both print, log and exit alike: frame-net runs `frame`'s own argv.
// start_frame_program: idle OpenMP workers sleep (a merge shares the CPU with a SLAM) and
// the program's one heap is on huge pages; it re-executes the program once where its
// environment does not say so yet (core/common/thread_policy.hpp).
void start_frame_program(char** argv);
// The app's version flag, one subcommand required, the exit codes in its help, the logger.
void configure_frame_app(CLI::App& app);
// Lists the exit codes in every subcommand's help, parses argv and returns the exit code:
// the subcommand's, kExitOk for --help and --version, kExitBadInput for bad options.
int run_frame_app(CLI::App& app, const Status& status, int argc, char** argv);
inline constexpr const char* kFrameAppDescription =
    "FRAME: merges the 3D LiDAR maps of a team of robots, with no initial guess.";

// One function a file. `frame` (frame_cli.cpp) runs merge, describe, simulate and security;
// frame-net (frame_net_main.cpp) runs the swarm commands (daemon/network_program.hpp).
void add_merge_commands(CLI::App& app, Status& status);     // merge, describe
void add_simulate_command(CLI::App& app, Status& status);   // simulate (sim/)
void add_swarm_commands(CLI::App& app, Status& status);     // peers, results, export (frame-net)
void add_echo_command(CLI::App& app, Status& status);       // echo (cmd_echo.cpp, frame-net)

// The network options of the commands that join a running swarm as one more participant
// (peers, results, export, echo). The participant binds to loopback unless --config names
// a robot config whose network section says otherwise.
struct NetOptions {
  std::string config;
  int domain = 0;
  std::string backend = "fastdds";
  double wait_s = 3.0;
  bool json_out = false;
};
// --config, --domain, --backend; --wait and --json when the command has them.
void add_net_options(CLI::App* cmd, NetOptions& o, bool wait_and_json = true);
// The transport config these options name. A config whose network section does not fit this
// host (an interface without an IPv4 address) is a ConfigError naming the file and the key.
transport::TransportConfig transport_config(const NetOptions& o, const CLI::App* cmd);
// The participant's description in messages: "domain 42 (fastdds)".
std::string describe_network(const transport::TransportConfig& t);

// Runs a command body and stores its exit code; an exception becomes an error line and the
// exit code of its kind (bad input or config: kExitBadInput, anything else: kExitRuntime).
int run_guarded(const char* command, const std::function<int()>& body);

}  // namespace frame::cli
