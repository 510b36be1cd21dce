// The swarm commands (peers, results, export, echo) join a running swarm over DDS, and DDS
// is both vendors' libraries: Fast DDS (with OpenSSL, SQLite, TinyXML2, foonathan_memory)
// and Cyclone (with iceoryx), linked BIND_NOW, so a program that links them resolves every
// one of their symbols at each start, and `frame` starts twice (ensure_passive_wait's
// re-execution). The commands that merge offline (merge, describe, simulate) use none of it,
// so the swarm commands live in a second program, frame-net, and `frame` hands such a
// command line to it whole: same argv, same environment, same exit code and output.
#pragma once

#include "daemon/commands.hpp"

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace frame::cli {

// A swarm command: its name and the one-line help `frame --help` lists it with.
struct NetworkCommand {
  const char* name;
  const char* help;
};

// The swarm commands, in the order `frame --help` lists them.
const std::vector<NetworkCommand>& network_commands();

// The help of the swarm command `name` (frame-net registers its commands with it, so both
// programs' --help agree); std::logic_error when `name` is no swarm command.
const char* network_command_help(const std::string& name);

// Whether `name` (a command line's first argument) is a swarm command.
bool is_network_command(const char* name);

// frame-net's path: next to the running program (a build tree), else the package's place
// relative to it (FRAME_NET_FROM_BINDIR: bin/ -> libexec/frame/). Empty when neither exists.
std::string network_program_path();

// Replaces this process by frame-net with the same argv. Returns only when that fails (no
// frame-net, or exec fails), after an error line naming the path: kExitRuntime.
int exec_network_program(char** argv);

// Registers each swarm command in `frame` as a forwarder, so that `frame --help` (and so
// frame(1)) lists it. `frame` hands `frame CMD ...` to frame-net before it parses anything
// (is_network_command of argv[1]); a forwarder that still runs execs frame-net with `argv`.
void add_network_forwarders(CLI::App& app, Status& status, char** argv);

}  // namespace frame::cli
