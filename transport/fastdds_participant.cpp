#include "transport/fastdds_participant.hpp"

#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>

#include "transport/topics.hpp"

namespace frame::transport {

std::shared_ptr<eprosima::fastdds::rtps::UDPv4TransportDescriptor> use_only(
    eprosima::fastdds::dds::DomainParticipantQos& q, const std::vector<std::string>& addresses, bool shared_memory) {
  q.transport().use_builtin_transports = false;
  q.transport().user_transports.clear();
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  for (const auto& a : addresses) udp->interfaceWhiteList.push_back(a);
  udp->sendBufferSize = kSocketBufferBytes;
  udp->receiveBufferSize = kSocketBufferBytes;
  q.transport().user_transports.push_back(udp);
  if (shared_memory)
    q.transport().user_transports.push_back(std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>());
  // Remote multicast locators are not kept (transport/README.md, "Mixed vendors").
  // libfastrtps 2.9.1 opens an output channel only for the locators that the "all
  // readers" selection picks; when two remote readers share a multicast locator that
  // selection is the multicast one, yet the directed heartbeat to a newly matched reader
  // goes to its unicast locator, which then has no entry in the UDP transport's statistics
  // table: OutputTrafficManager.hpp:87 asserts (Debian builds it with FASTDDS_STATISTICS
  // and assertions) and the process aborts. Cyclone announces a default multicast locator
  // for every participant (Fast DDS does not), so two Cyclone readers trigger it, and so
  // can any remote participant, hostile or not. With no remote multicast locator kept,
  // every selection is unicast and every unicast locator gets its channel. Discovery
  // still uses multicast: SPDP announcements go to the initial peers list.
  q.allocation().locators.max_multicast_locators = 0;
  return udp;
}

}  // namespace frame::transport
