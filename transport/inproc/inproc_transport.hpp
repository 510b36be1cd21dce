// In-process bus: Transport objects created with the same domain id in one process see
// each other, with the semantics of the DDS backends (see transport/README.md):
// no delivery to the publishing transport itself, transient-local history of descriptor
// batches (keep-last history_depth per (robot_id, batch)) and merge results (keep-last 1
// per (robot_id, peer_id)) replayed to transports that start later, keyframes only to
// transports with subscribe_keyframes, on_participant on start/stop of another member.
// Each transport delivers on its own thread, in publish order.
#pragma once

#include "transport/transport.hpp"

namespace frame::transport {

std::unique_ptr<Transport> make_inproc_transport(const TransportConfig& config);

}  // namespace frame::transport
