// Cyclone DDS 0.10 backend of the Transport seam (plain C API). See transport/README.md.
#pragma once

#include <string>

#include "transport/transport.hpp"

namespace frame::transport {

std::unique_ptr<Transport> make_cyclone_transport(const TransportConfig& config);

// The Cyclone XML configuration a config gives (interfaces, peers): exposed for tests/docs.
std::string cyclone_config_xml(const TransportConfig& config);

}  // namespace frame::transport
