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
