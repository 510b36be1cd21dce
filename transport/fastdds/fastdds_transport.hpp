// Fast DDS 2.9 backend of the Transport seam. See transport/README.md for topics and QoS.
#pragma once

#include "transport/transport.hpp"

namespace frame::transport {

std::unique_ptr<Transport> make_fastdds_transport(const TransportConfig& config);

}  // namespace frame::transport
