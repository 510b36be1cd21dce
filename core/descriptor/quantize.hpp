// Descriptors on the wire, quantised: one byte a dimension with a per-vector affine map
// (value = offset + step * code). q goes to every peer on the descriptor topic; w only with
// a sphere, for the candidate pairs.
//
// Why 8 bits and affine: the fourier backend's q (core/descriptor/fourier.cpp) is block-
// weighted and non-negative (0..4), its w holds proximities in (0, 1]. An affine byte keeps
// the quantisation error at (max - min) / 510 a dimension, far below the q distance between
// places and the w shifts a yaw bin makes (bench/bench_bytes.cpp and tests/test_quantize.cpp
// measure recall and the yaw error, quantised vs float). q + pose + id then fits 160 B a
// keyframe: 72 + 48 + 4 = 124 B, from 1268 B with float q and w.
//
// unpack() is the decoder of untrusted bytes: it checks the code count and that offset and
// step are finite and in range before it allocates, and says which check failed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace frame {

// Dimensions a packed vector may have. q: the fourier backend has 64; a learned backend
// (OREOS-style) a few hundred at most. w: 2 x sectors, sectors <= 128 (DescriptorConfig).
constexpr std::size_t kMaxPackedQDims = 256;
constexpr std::size_t kMaxPackedWDims = 256;

// Bytes of the affine header (float offset + float step) and of a packed vector.
constexpr std::size_t kPackedHeaderBytes = 8;
constexpr std::size_t packed_bytes(std::size_t dims) { return kPackedHeaderBytes + dims; }
// The fourier backend's sizes: q 64 -> 72 B (from 256), w 240 -> 248 B (from 960).
constexpr std::size_t kFourierQDims = 64;
constexpr std::size_t kFourierWDims = 240;
constexpr std::size_t kPackedQBytes = packed_bytes(kFourierQDims);
constexpr std::size_t kPackedWBytes = packed_bytes(kFourierWDims);

// Largest |offset| and |offset + 255 * step| a decoder accepts: far beyond any descriptor
// value (q <= 4, w <= 1), small enough that no decoded value overflows a float.
constexpr float kMaxPackedMagnitude = 1.0e6f;

// value[i] = offset + step * codes[i]; step >= 0 (0 for a constant vector).
struct PackedQ {
  float offset = 0.0f;
  float step = 0.0f;
  std::vector<uint8_t> codes;
};

// The same encoding for w (its own type so that a q is never decoded with w's limits).
struct PackedW {
  float offset = 0.0f;
  float step = 0.0f;
  std::vector<uint8_t> codes;
};

enum class UnpackCheck {
  dims,        // codes.size() is 0, above the limit, or not the expected count
  offset,      // offset not finite or |offset| > kMaxPackedMagnitude
  step,        // step not finite, negative, or the top code beyond kMaxPackedMagnitude
};

struct UnpackError {
  UnpackCheck check;
  double value;  // what was seen (the count, the offset or the step)
  double limit;  // the bound it broke
};

const char* to_string(UnpackCheck c);

// Non-finite inputs are packed as the vector's minimum (the backends never produce them;
// a packer must not turn one into garbage codes). An empty input packs to no codes.
PackedQ pack_q(const std::vector<float>& q);
PackedW pack_w(const std::vector<float>& w);

// The header checks of unpack_q / unpack_w alone (what validate() of a wire message runs
// before it stores codes): `dims` codes, expected_dims (0: any) and the vector's limit.
std::optional<UnpackError> check_packed_q(float offset, float step, std::size_t dims, std::size_t expected_dims = 0);
std::optional<UnpackError> check_packed_w(float offset, float step, std::size_t dims, std::size_t expected_dims = 0);

// expected_dims: the backend's q_size()/w_size(), or 0 to accept any count 1..limit.
struct UnpackedVector {
  std::vector<float> values;             // empty when error is set
  std::optional<UnpackError> error;
};
UnpackedVector unpack_q(const PackedQ& p, std::size_t expected_dims = 0);
UnpackedVector unpack_w(const PackedW& p, std::size_t expected_dims = 0);

}  // namespace frame
