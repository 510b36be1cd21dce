#include "daemon/network_program.hpp"

#include "core/io/exit_codes.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <stdexcept>
#include <system_error>

#ifndef FRAME_NET_FROM_BINDIR
#error "FRAME_NET_FROM_BINDIR (frame-net's directory relative to frame's installed one) is set by daemon/CMakeLists.txt"
#endif

namespace frame::cli {

namespace {

constexpr const char* kNetworkProgram = "frame-net";

// Where frame-net may be, in order: next to this program, then the package's place.
std::vector<std::filesystem::path> network_program_candidates() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  const std::filesystem::path dir = self.parent_path();
  return {dir / kNetworkProgram, (dir / FRAME_NET_FROM_BINDIR / kNetworkProgram).lexically_normal()};
}

}  // namespace

const std::vector<NetworkCommand>& network_commands() {
  static const std::vector<NetworkCommand> commands = {
      {"peers", "List the robots of a running swarm (their heartbeats)"},
      {"results", "List the merge results (T12) the swarm has published"},
      {"export",
       "Fetch every robot's map as spheres and write the merged map (PCD). --json prints what it wrote and "
       "from whom. Exit 0 all merged; 3 partial: a robot heard but linked by no result; 1 partial: a robot "
       "not heard or not answering, or a fault; 2 bad option or config (--frame names no robot heard)"},
      {"echo",
       "Print a topic's samples live, one JSON object a line (summaries: descriptor batches as robot, "
       "keyframe ids and bytes; sphere chunks as sizes and crc; results with their 4x4 transform). "
       "Exit 0, or 1 when --timeout passes before --count samples, 2 bad option or config"},
  };
  return commands;
}

const char* network_command_help(const std::string& name) {
  for (const NetworkCommand& c : network_commands())
    if (name == c.name) return c.help;
  throw std::logic_error("network_command_help: \"" + name + "\" is no swarm command");
}

bool is_network_command(const char* name) {
  if (name == nullptr) return false;
  for (const NetworkCommand& c : network_commands())
    if (std::strcmp(name, c.name) == 0) return true;
  return false;
}

std::string network_program_path() {
  for (const std::filesystem::path& p : network_program_candidates())
    if (::access(p.c_str(), X_OK) == 0) return p.string();
  return {};
}

int exec_network_program(char** argv) {
  const std::string path = network_program_path();
  if (path.empty()) {
    std::cerr << "frame " << argv[1] << ": error: the swarm commands run in " << kNetworkProgram
              << ", which is not an executable at";
    const char* sep = " ";
    for (const std::filesystem::path& p : network_program_candidates()) {
      std::cerr << sep << p.string();
      sep = " nor at ";
    }
    std::cerr << " (install the whole package)" << std::endl;
    return kExitRuntime;
  }
  ::execv(path.c_str(), argv);
  std::cerr << "frame " << argv[1] << ": error: cannot run " << path << ": " << std::strerror(errno) << std::endl;
  return kExitRuntime;
}

void add_network_forwarders(CLI::App& app, Status& status, char** argv) {
  for (const NetworkCommand& c : network_commands()) {
    CLI::App* sub = app.add_subcommand(c.name, c.help);
    // Every option and argument, --help included, is frame-net's to parse.
    sub->set_help_flag();
    sub->allow_extras();
    sub->callback([&status, argv] { status.exit_code = exec_network_program(argv); });
  }
}

}  // namespace frame::cli
