// What a Fast DDS payload claims, checked before the fastddsgen-generated code allocates
// from it: the receive path (fastdds_transport.cpp's CheckedType, transport/fastdds_participant.hpp)
// and the CDR fuzz target
// (tests/fuzz/fuzz_cdr.cpp) ask the same question.
#pragma once

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastdds/rtps/common/SerializedPayload.h>

#include <array>
#include <cstdint>
#include <string>

#include "frame.h"
#include "transport/validate.hpp"

namespace frame::transport {

// What a payload claims, checked before the generated code allocates from it. fastcdr
// checks a sequence's length only against one byte an element; a KeyframeDescriptor takes
// ~152 bytes in memory, so a 1 MB DescriptorBatch claiming a million keyframes allocated
// 152 MB. The other types' sequences hold 2- or 4-byte numbers: at most 4x their payload.
template <class Idl>
inline bool plausible(const eprosima::fastrtps::rtps::SerializedPayload_t&) {
  return true;
}
// DescriptorBatch's fields before its keyframes, read in idl/frame.idl's order: robot_id,
// batch, backend, origin[3], then the keyframes' count. Every one of them must be read:
// fastcdr does not write alignment padding (the bytes before a double are whatever the
// payload buffer held), so a count read where the origin begins reads padding or a double.
template <>
inline bool plausible<idl::DescriptorBatch>(const eprosima::fastrtps::rtps::SerializedPayload_t& p) {
  eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(p.data), p.length);
  eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
  cdr.read_encapsulation();
  std::string robot_id, backend;
  uint32_t batch = 0, keyframes = 0;
  std::array<double, 3> origin{};
  cdr >> robot_id >> batch >> backend >> origin >> keyframes;
  return keyframes <= WireLimits{}.max_batch_keyframes;
}

}  // namespace frame::transport
