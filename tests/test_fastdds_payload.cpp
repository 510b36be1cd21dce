// What the Fast DDS backend's receive path asks of a payload before the generated code reads
// it (transport/fastdds/cdr_plausible.hpp), on payloads the generated code itself wrote.
#include <gtest/gtest.h>

#include <cstring>

#include "frame.h"
#include "framePubSubTypes.h"
#include "transport/fastdds/cdr_plausible.hpp"

namespace idl = frame::idl;
using eprosima::fastrtps::rtps::SerializedPayload_t;
using frame::transport::plausible;

namespace {

idl::DescriptorBatch batch_of(size_t keyframes) {
  idl::DescriptorBatch b;
  b.robot_id("robot1");  // with "fourier", 4 bytes of padding before the origin
  b.batch(7);
  b.backend("fourier");
  b.origin({12.3456789012345, -5.1, 0.7});  // not a float's double: every byte of it is set
  for (size_t k = 0; k < keyframes; ++k) {
    idl::KeyframeDescriptor d;
    d.keyframe(static_cast<int32_t>(k));
    d.rotation({0.0f, 0.0f, 0.0f, 1.0f});
    d.q_codes(std::vector<uint8_t>(64, 3));
    b.keyframes().push_back(d);
  }
  return b;
}

// The payload `b` is written into, in a buffer that held other bytes before (Fast DDS reuses
// its payload buffers): fastcdr leaves alignment padding as it finds it.
bool serialize_into_used_buffer(idl::DescriptorBatch& b, SerializedPayload_t& payload, uint8_t old_byte) {
  idl::DescriptorBatchPubSubType type;
  payload.reserve(type.getSerializedSizeProvider(&b)());
  std::memset(payload.data, old_byte, payload.max_size);
  return type.serialize(&b, &payload);
}

}  // namespace

// An honest batch is plausible whatever its padding holds: a count read at the wrong offset
// reads padding or the origin, and refuses the batch.
TEST(FastddsPayload, AnHonestDescriptorBatchIsPlausibleWhateverItsPaddingHolds) {
  for (const uint8_t old_byte : {uint8_t{0x00}, uint8_t{0xAB}, uint8_t{0xFF}}) {
    idl::DescriptorBatch b = batch_of(10);
    SerializedPayload_t payload;
    ASSERT_TRUE(serialize_into_used_buffer(b, payload, old_byte));
    EXPECT_TRUE(plausible<idl::DescriptorBatch>(payload)) << "padding 0x" << std::hex << int(old_byte);
    idl::DescriptorBatch back;
    idl::DescriptorBatchPubSubType type;
    ASSERT_TRUE(type.deserialize(&payload, &back));
    EXPECT_EQ(back.keyframes().size(), 10u);
    EXPECT_EQ(back.origin(), b.origin());
  }
}

// A batch of more keyframes than a batch may hold is refused before it is read.
TEST(FastddsPayload, ABatchClaimingMoreKeyframesThanTheLimitIsRefused) {
  const size_t limit = frame::transport::WireLimits{}.max_batch_keyframes;
  idl::DescriptorBatch at = batch_of(limit), over = batch_of(limit + 1);
  SerializedPayload_t p_at, p_over;
  ASSERT_TRUE(serialize_into_used_buffer(at, p_at, 0xAB));
  ASSERT_TRUE(serialize_into_used_buffer(over, p_over, 0xAB));
  EXPECT_TRUE(plausible<idl::DescriptorBatch>(p_at));
  EXPECT_FALSE(plausible<idl::DescriptorBatch>(p_over));
}
