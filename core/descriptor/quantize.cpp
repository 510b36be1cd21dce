#include "core/descriptor/quantize.hpp"

#include <algorithm>
#include <cmath>

namespace frame {
namespace {

constexpr float kTopCode = 255.0f;

template <class Packed>
Packed pack(const std::vector<float>& v) {
  Packed p;
  if (v.empty()) return p;
  float lo = INFINITY, hi = -INFINITY;
  for (float x : v)
    if (std::isfinite(x)) lo = std::min(lo, x), hi = std::max(hi, x);
  if (!std::isfinite(lo)) lo = hi = 0.0f;  // no finite value at all
  lo = std::clamp(lo, -kMaxPackedMagnitude, kMaxPackedMagnitude);
  hi = std::clamp(hi, lo, kMaxPackedMagnitude);
  p.offset = lo;
  p.step = (hi - lo) / kTopCode;
  p.codes.resize(v.size());
  const float inv = p.step > 0.0f ? 1.0f / p.step : 0.0f;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const float x = std::isfinite(v[i]) ? std::clamp(v[i], lo, hi) : lo;
    p.codes[i] = static_cast<uint8_t>(std::clamp(std::lround((x - lo) * inv), 0L, 255L));
  }
  return p;
}

std::optional<UnpackError> check_header(float offset, float step, std::size_t n, std::size_t expected,
                                        std::size_t limit) {
  if (n == 0 || n > limit || (expected != 0 && n != expected))
    return UnpackError{UnpackCheck::dims, static_cast<double>(n), static_cast<double>(expected != 0 ? expected : limit)};
  if (!(std::isfinite(offset) && std::abs(offset) <= kMaxPackedMagnitude))
    return UnpackError{UnpackCheck::offset, offset, kMaxPackedMagnitude};
  const double top = static_cast<double>(offset) + kTopCode * static_cast<double>(step);
  if (!(std::isfinite(step) && step >= 0.0f && std::abs(top) <= kMaxPackedMagnitude))
    return UnpackError{UnpackCheck::step, step, kMaxPackedMagnitude};
  return std::nullopt;
}

template <class Packed>
UnpackedVector unpack(const Packed& p, std::size_t expected, std::size_t limit) {
  UnpackedVector out;
  const std::size_t n = p.codes.size();
  if ((out.error = check_header(p.offset, p.step, n, expected, limit))) return out;
  out.values.resize(n);
  for (std::size_t i = 0; i < n; ++i) out.values[i] = p.offset + p.step * static_cast<float>(p.codes[i]);
  return out;
}

}  // namespace

const char* to_string(UnpackCheck c) {
  switch (c) {
    case UnpackCheck::dims: return "dims";
    case UnpackCheck::offset: return "offset";
    case UnpackCheck::step: return "step";
  }
  return "unknown";
}

PackedQ pack_q(const std::vector<float>& q) { return pack<PackedQ>(q); }
PackedW pack_w(const std::vector<float>& w) { return pack<PackedW>(w); }

std::optional<UnpackError> check_packed_q(float offset, float step, std::size_t dims, std::size_t expected_dims) {
  return check_header(offset, step, dims, expected_dims, kMaxPackedQDims);
}
std::optional<UnpackError> check_packed_w(float offset, float step, std::size_t dims, std::size_t expected_dims) {
  return check_header(offset, step, dims, expected_dims, kMaxPackedWDims);
}

UnpackedVector unpack_q(const PackedQ& p, std::size_t expected_dims) {
  return unpack(p, expected_dims, kMaxPackedQDims);
}
UnpackedVector unpack_w(const PackedW& p, std::size_t expected_dims) {
  return unpack(p, expected_dims, kMaxPackedWDims);
}

}  // namespace frame
