#include "daemon/commands.hpp"

#include "config/config.hpp"
#include "core/common/thread_policy.hpp"
#include "daemon/preflight.hpp"
#include "core/io/sequence.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <iostream>
#include <stdexcept>

namespace frame::cli {

void start_frame_program(char** argv) {
  StartEnvironment start;
  start.heap_on_huge_pages = true;
  start.one_heap = true;
  ensure_passive_wait(argv, start);
}

void configure_frame_app(CLI::App& app) {
  app.set_version_flag("--version", std::string("frame ") + FRAME_VERSION);
  app.require_subcommand(1);
  app.footer(exit_codes_help());
  spdlog::set_default_logger(spdlog::stderr_color_mt("frame"));
}

int run_frame_app(CLI::App& app, const Status& status, int argc, char** argv) {
  for (CLI::App* sub : app.get_subcommands({})) sub->footer(exit_codes_help());
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 prints help/version as a "success" error; bad options are bad input.
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitBadInput;
  }
  return status.exit_code;
}

void add_net_options(CLI::App* cmd, NetOptions& o, bool wait_and_json) {
  cmd->add_option("--config,-c", o.config, "Take the network section (backend, domain, interfaces, peers) "
                                           "from this robot config");
  cmd->add_option("--domain", o.domain, "DDS domain id (when no --config)")->capture_default_str()->check(CLI::Range(0, 232));
  cmd->add_option("--backend", o.backend, "fastdds | cyclonedds (when no --config)")->capture_default_str();
  if (wait_and_json) {
    cmd->add_option("--wait", o.wait_s, "Seconds to listen before answering")->capture_default_str()->check(CLI::Range(0.0, 3600.0));
    cmd->add_flag("--json", o.json_out, "Print JSON instead of a table");
  }
}

transport::TransportConfig transport_config(const NetOptions& o, const CLI::App* cmd) {
  transport::TransportConfig t;
  if (!o.config.empty()) {
    const DaemonConfig c = load_config(o.config);
    check_network(c, o.config);
    t = c.transport;
    if (cmd->count("--domain")) t.domain_id = o.domain;
    if (cmd->count("--backend")) t.backend = o.backend;
  } else {
    t.domain_id = o.domain;
    t.backend = o.backend;
  }
  if (t.backend != "fastdds" && t.backend != "cyclonedds" && t.backend != "inproc")
    throw InputError("--backend: \"" + t.backend + "\" is not one of fastdds, cyclonedds, inproc");
  t.subscribe_keyframes = false;
  return t;
}

std::string describe_network(const transport::TransportConfig& t) {
  return "domain " + std::to_string(t.domain_id) + " (" + t.backend + ")";
}

int run_guarded(const char* command, const std::function<int()>& body) {
  try {
    return body();
  } catch (const ConfigError& e) {
    std::cerr << "frame " << command << ": error: " << e.what() << std::endl;
    return kExitBadInput;
  } catch (const InputError& e) {
    std::cerr << "frame " << command << ": error: " << e.what() << std::endl;
    return kExitBadInput;
  } catch (const std::invalid_argument& e) {
    std::cerr << "frame " << command << ": error: " << e.what() << std::endl;
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "frame " << command << ": " << e.what() << std::endl;
    return kExitRuntime;
  }
}

}  // namespace frame::cli
