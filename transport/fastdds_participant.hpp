// What every Fast DDS participant FRAME creates (the FRAME backend, transport/fastdds/, and
// the ROS 2 node, transport/ros2/fastdds_node.cpp) shares: its transports, which keep THE
// NETWORK RULE (nothing bound to or sent from an interface that is not configured), and the
// wrapper that keeps a hostile payload from reaching the generated code.
#pragma once

#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/rtps/common/SerializedPayload.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>

#include <exception>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace frame::transport {

// Replaces the transports of `q` by UDPv4 restricted (interfaceWhiteList) to `addresses`
// (interface_addresses() of the configured interfaces, default lo -> 127.0.0.1) with
// kSocketBufferBytes socket buffers, plus shared memory when `shared_memory`; the builtin
// transports are off (they would bind every interface), and no remote multicast locator is
// kept (see the .cpp). Returns the UDP descriptor, for settings of the caller's own.
std::shared_ptr<eprosima::fastdds::rtps::UDPv4TransportDescriptor> use_only(
    eprosima::fastdds::dds::DomainParticipantQos& q, const std::vector<std::string>& addresses, bool shared_memory);

// Set on the thread where a sample failed to deserialise (CheckedType); a reader clears it
// before each take and, when it is set afterwards, counts a dropped sample.
inline thread_local bool t_deserialize_failed = false;

// A generated type (fastddsgen's PubSubType, owned), except that deserialize() never throws
// and never leaves a half-read sample. The generated code catches only fastcdr's
// NotEnoughMemoryException (a truncated payload: it returns false, and Fast DDS 2.9 drops the
// sample). Anything else, e.g. the std::bad_alloc of a sequence whose claimed length passes
// fastcdr's one-byte-an-element check but not memory, would leave take_next_sample with the
// sample still at the head of the history (failing every later take) or, when Fast DDS
// deserialises on its receive thread to compute the key of a keyed sample sent without a key
// hash, end the process. `Plausible` checks what the payload claims before the generated code
// allocates from it. Any failure gives a default sample, false (Fast DDS drops it) and
// t_deserialize_failed (the reader drops and counts it, should a take still return it).
template <class Idl, bool (*Plausible)(const eprosima::fastrtps::rtps::SerializedPayload_t&)>
class CheckedType final : public eprosima::fastdds::dds::TopicDataType {
  using Payload = eprosima::fastrtps::rtps::SerializedPayload_t;

 public:
  explicit CheckedType(eprosima::fastdds::dds::TopicDataType* inner) : inner_(inner) {
    setName(inner_->getName());
    m_typeSize = inner_->m_typeSize;
    m_isGetKeyDefined = inner_->m_isGetKeyDefined;
    auto_fill_type_object(inner_->auto_fill_type_object());
    auto_fill_type_information(inner_->auto_fill_type_information());
  }
  bool serialize(void* data, Payload* payload) override { return inner_->serialize(data, payload); }
  bool deserialize(Payload* payload, void* data) override {
    bool ok = false;
    try {
      ok = Plausible(*payload) && inner_->deserialize(payload, data);
    } catch (...) {
      ok = false;
    }
    if (!ok) {
      t_deserialize_failed = true;
      try {
        *static_cast<Idl*>(data) = Idl();
      } catch (...) {
      }
    }
    return ok;
  }
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    return inner_->getSerializedSizeProvider(data);
  }
  void* createData() override { return inner_->createData(); }
  void deleteData(void* data) override { inner_->deleteData(data); }
  bool getKey(void* data, eprosima::fastrtps::rtps::InstanceHandle_t* handle, bool force_md5) override {
    return inner_->getKey(data, handle, force_md5);
  }
  bool is_bounded() const override { return inner_->is_bounded(); }
  bool is_plain() const override { return inner_->is_plain(); }
  bool construct_sample(void* memory) const override { return inner_->construct_sample(memory); }

 private:
  std::unique_ptr<eprosima::fastdds::dds::TopicDataType> inner_;
};

// A reader's receive loop (on_data_available): takes its samples one at a time until none is
// left. It runs on a Fast DDS receive thread, where an exception would end the process, so
// nothing escapes it:
// - each valid sample goes to `on_sample(Idl&&, const SampleInfo&)`;
// - a sample that did not deserialise (CheckedType) is already dropped, and counted by
//   `on_undeserialisable()`;
// - an exception from a take or from `on_sample` is counted by `on_fault(const char* what)`,
//   and the loop goes on to the next sample. `on_fault` and `on_undeserialisable` must not
//   throw.
// Takes that throw kMaxFaultsInARow times in a row end this notification: a take that keeps
// failing must not spin the receive thread. What is left is taken at the next notification.
template <class Idl, class OnSample, class OnUndeserialisable, class OnFault>
void take_each(eprosima::fastdds::dds::DataReader* r, OnSample&& on_sample, OnUndeserialisable&& on_undeserialisable,
               OnFault&& on_fault) noexcept {
  constexpr int kMaxFaultsInARow = 16;
  int faults_in_a_row = 0;
  for (;;) {
    try {
      Idl sample;
      eprosima::fastdds::dds::SampleInfo info;
      t_deserialize_failed = false;
      const eprosima::fastrtps::types::ReturnCode_t rc = r->take_next_sample(&sample, &info);
      if (t_deserialize_failed) {  // Fast DDS dropped it (rc is not OK) or, should it not, it is dropped here
        on_undeserialisable();
        continue;
      }
      if (rc != eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) return;
      faults_in_a_row = 0;
      if (!info.valid_data) continue;
      on_sample(std::move(sample), info);
    } catch (const std::exception& e) {
      on_fault(e.what());
      if (++faults_in_a_row >= kMaxFaultsInARow) return;
    } catch (...) {
      on_fault("an exception that is not a std::exception");
      if (++faults_in_a_row >= kMaxFaultsInARow) return;
    }
  }
}

}  // namespace frame::transport
