// libFuzzer target: raw bytes as the serialized payload of a sample (CDR encapsulation
// header included), deserialised by the fastddsgen-generated PubSubType of each IDL type,
// as the Fast DDS backend receives them; what deserialises is mapped to the plain message
// and validated (transport/validate.hpp). Findings: crashes, sanitizer reports and large
// allocations (-malloc_limit_mb). Payloads are first checked and exceptions caught as the
// backend's CheckedType does (any exception is a dropped sample there), and counted in the
// final line. Built by tests/fuzz/CMakeLists.txt, which runs fastddsgen on idl/frame.idl.
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <fastcdr/exceptions/Exception.h>
#include <fastdds/rtps/common/SerializedPayload.h>

#include "frame.h"
#include "framePubSubTypes.h"
#include "transport/fastdds/cdr_plausible.hpp"
#include "transport/fastdds/idl_map.hpp"
#include "transport/validate.hpp"

using namespace frame::transport;
namespace idl = frame::idl;

namespace {

uint64_t g_exceptions = 0;
std::vector<std::string> g_kinds;  // distinct exception messages seen (first 8)

void note(const char* what) {
  ++g_exceptions;
  if (g_kinds.size() >= 8) return;
  for (const auto& k : g_kinds)
    if (k == what) return;
  g_kinds.emplace_back(what);
}

template <class PubSub, class Idl, class Map>
void feed(const uint8_t* data, size_t size, Map&& map) {
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(size));
  if (size) std::memcpy(payload.data, data, size);
  payload.length = static_cast<uint32_t>(size);
  PubSub type;
  Idl sample;
  bool ok = false;
  try {
    // As the backend's CheckedType: what a payload claims is checked before it allocates.
    ok = plausible<Idl>(payload) && type.deserialize(&payload, &sample);
  } catch (const eprosima::fastcdr::exception::Exception& e) {
    note(e.what());
    return;
  } catch (const std::exception& e) {
    note(e.what());
    return;
  } catch (...) {
    note("not a std::exception");
    return;
  }
  if (!ok) return;
  const auto r = validate(map(sample));
  if (r) (void)describe(*r);
}

// The backend's own mapping (transport/fastdds/idl_map.hpp), so what is validated here is
// what the backend would deliver.
template <class Msg>
Msg map(const typename fastdds_map::IdlOf<Msg>::type& d) {
  return fastdds_map::from_idl<Msg>(d);
}

struct Report {
  ~Report() {
    std::fprintf(stderr, "fuzz_cdr: %llu inputs threw while deserialising\n", (unsigned long long)g_exceptions);
    for (const auto& k : g_kinds) std::fprintf(stderr, "fuzz_cdr:   %s\n", k.c_str());
  }
} g_report;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t which = data[0] % 6;
  ++data;
  --size;
  switch (which) {
    case 0: feed<idl::DescriptorBatchPubSubType, idl::DescriptorBatch>(data, size, map<DescriptorBatch>); break;
    case 1: feed<idl::RobotStatusPubSubType, idl::RobotStatus>(data, size, map<Status>); break;
    case 2: feed<idl::SubmapRequestPubSubType, idl::SubmapRequest>(data, size, map<SubmapRequest>); break;
    case 3: feed<idl::SubmapChunkPubSubType, idl::SubmapChunk>(data, size, map<SubmapChunk>); break;
    case 4: feed<idl::MergeResultPubSubType, idl::MergeResult>(data, size, map<MergeResultMsg>); break;
    default: feed<idl::KeyframeInputPubSubType, idl::KeyframeInput>(data, size, map<KeyframeMsg>); break;
  }
  return 0;
}
