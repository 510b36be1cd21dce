// peers, results, export: read a running swarm over DDS (placeholder until framed lands).
#include "daemon/commands.hpp"

namespace frame::cli {
void add_swarm_commands(CLI::App&, Status&) {}
}  // namespace frame::cli
