// libFuzzer target: raw bytes as the CDR payload of a sample (after its 4-byte encapsulation
// header), decoded as Cyclone DDS decodes what arrives: dds_stream_normalize_data (bounds,
// byte order, sequence lengths against the payload) and, when that accepts it,
// dds_stream_read into the idlc-generated C struct of the type, then freed. Every wire type
// of idl/frame.idl. Findings: crashes, sanitizer reports, large allocations. libddsc is
// Debian's (not instrumented), so libFuzzer's coverage guidance sees only this file: the
// search is close to random inside Cyclone, and a finding is still a finding.
#include <cstdint>
#include <cstdlib>
#include <cstring>

extern "C" {
#include "dds/dds.h"
#include "dds/ddsi/ddsi_cdrstream.h"
#include "frame.h"
}

namespace {

// XCDR1 (plain CDR): what the @final types of idl/frame.idl use on the wire.
constexpr uint32_t kXcdr1 = 1;

const dds_topic_descriptor_t* const kTypes[] = {
    &frame_idl_DescriptorBatch_desc, &frame_idl_RobotStatus_desc, &frame_idl_SubmapRequest_desc,
    &frame_idl_SubmapChunk_desc,     &frame_idl_MergeResult_desc, &frame_idl_KeyframeInput_desc,
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2 || size > (1u << 24)) return 0;
  const dds_topic_descriptor_t* desc = kTypes[data[0] % 6];
  const bool bswap = (data[1] & 1) != 0;  // a big-endian sender
  data += 2;
  size -= 2;
  // normalize works in place and reads 4- and 8-byte words: an aligned copy, as Cyclone's
  // receive buffers are.
  void* buf = std::aligned_alloc(8, (size + 7) & ~size_t{7});
  if (!buf) return 0;
  if (size) std::memcpy(buf, data, size);
  uint32_t off = 0;
  if (dds_stream_normalize_data(static_cast<char*>(buf), &off, static_cast<uint32_t>(size), bswap, kXcdr1,
                                desc->m_ops)) {
    dds_istream_t is;
    dds_istream_init(&is, static_cast<uint32_t>(size), buf, kXcdr1);
    void* sample = std::calloc(1, desc->m_size);
    if (sample) {
      dds_stream_read(&is, static_cast<char*>(sample), desc->m_ops);
      dds_stream_free_sample(sample, desc->m_ops);
      std::free(sample);
    }
    dds_istream_fini(&is);
  }
  std::free(buf);
  return 0;
}
