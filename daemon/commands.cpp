#include "daemon/commands.hpp"

namespace frame::cli {

void register_commands(CLI::App& app, Status& status) {
  add_merge_commands(app, status);
  add_simulate_command(app, status);
  add_swarm_commands(app, status);
}

}  // namespace frame::cli
