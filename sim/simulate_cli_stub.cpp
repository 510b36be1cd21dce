#include "daemon/commands.hpp"
namespace frame::cli {
void add_simulate_command(CLI::App&, Status&) {}
}  // namespace frame::cli
