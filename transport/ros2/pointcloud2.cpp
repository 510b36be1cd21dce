#include "transport/ros2/pointcloud2.hpp"

#include <cmath>
#include <cstring>

namespace frame::transport::ros2 {

const char* to_string(CloudError e) {
  switch (e) {
    case CloudError::none: return "none";
    case CloudError::too_many_fields: return "too_many_fields";
    case CloudError::missing_field: return "missing_field";
    case CloudError::unsupported_type: return "unsupported_type";
    case CloudError::field_outside_point: return "field_outside_point";
    case CloudError::zero_point_step: return "zero_point_step";
    case CloudError::too_many_points: return "too_many_points";
    case CloudError::row_step_too_small: return "row_step_too_small";
    case CloudError::data_too_short: return "data_too_short";
    case CloudError::data_too_long: return "data_too_long";
    case CloudError::empty: return "empty";
    case CloudError::no_valid_point: return "no_valid_point";
  }
  return "unknown";
}

namespace {

struct Axis {
  uint32_t offset = 0;
  bool is_double = false;
};

// One coordinate at `p`, in the cloud's byte order. The host is little-endian (x86-64,
// aarch64: what FRAME runs on), so a big-endian cloud is byte-swapped.
inline double read_axis(const uint8_t* p, const Axis& a, bool swap) {
  if (a.is_double) {
    uint64_t u;
    std::memcpy(&u, p + a.offset, 8);
    if (swap) u = __builtin_bswap64(u);
    double d;
    std::memcpy(&d, &u, 8);
    return d;
  }
  uint32_t u;
  std::memcpy(&u, p + a.offset, 4);
  if (swap) u = __builtin_bswap32(u);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

DecodedCloud fail(CloudError e, uint64_t value, uint64_t limit) {
  DecodedCloud d;
  d.problem = {e, value, limit};
  return d;
}

}  // namespace

DecodedCloud decode_xyz(const PointCloud2& c, const CloudLimits& limits) {
  if (c.fields.size() > limits.max_fields) return fail(CloudError::too_many_fields, c.fields.size(), limits.max_fields);
  if (c.point_step == 0) return fail(CloudError::zero_point_step, 0, 0);
  Axis axes[3];
  const char* names[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    const PointField* f = nullptr;
    for (const auto& field : c.fields)
      if (field.name == names[k]) {
        f = &field;
        break;
      }
    if (!f) return fail(CloudError::missing_field, static_cast<uint64_t>(k), 0);
    if (f->datatype != static_cast<uint8_t>(PointFieldType::float32) &&
        f->datatype != static_cast<uint8_t>(PointFieldType::float64))
      return fail(CloudError::unsupported_type, f->datatype, static_cast<uint64_t>(k));
    axes[k].is_double = f->datatype == static_cast<uint8_t>(PointFieldType::float64);
    axes[k].offset = f->offset;
    const uint64_t end = static_cast<uint64_t>(f->offset) + (axes[k].is_double ? 8u : 4u);
    if (end > c.point_step) return fail(CloudError::field_outside_point, end, c.point_step);
  }
  const uint64_t width = c.width, height = c.height;
  const uint64_t n = width * height;  // both < 2^32: no overflow
  if (n == 0) return fail(CloudError::empty, 0, 0);
  if (n > limits.max_points) return fail(CloudError::too_many_points, n, limits.max_points);
  const uint64_t row_bytes = width * c.point_step;  // <= max_points * 2^32: fits
  if (height > 1 && c.row_step < row_bytes) return fail(CloudError::row_step_too_small, c.row_step, row_bytes);
  // The last row needs only its points; the rows before it a full row_step each. A single
  // row may declare row_step 0 (some drivers do): its points are what counts.
  const uint64_t need = (height - 1) * static_cast<uint64_t>(c.row_step) + row_bytes;
  if (c.data.size() < need) return fail(CloudError::data_too_short, c.data.size(), need);
  // More than the last row's padding is a cloud whose sizes do not describe its data.
  const uint64_t slack = height > 1 ? static_cast<uint64_t>(c.row_step) - row_bytes : 0;
  if (c.data.size() > need + slack) return fail(CloudError::data_too_long, c.data.size(), need + slack);

  DecodedCloud out;
  out.points.reserve(n);  // n <= max_points, and the data for n points is there
  const bool swap = c.is_bigendian;
  const double lim = limits.max_abs_coordinate_m;
  const uint8_t* base = c.data.data();
  for (uint64_t r = 0; r < height; ++r) {
    const uint8_t* row = base + r * c.row_step;
    for (uint64_t i = 0; i < width; ++i) {
      const uint8_t* p = row + i * c.point_step;
      const double x = read_axis(p, axes[0], swap), y = read_axis(p, axes[1], swap), z = read_axis(p, axes[2], swap);
      // NaN fails every comparison: one test rejects NaN, infinities and absurd values.
      if (!(std::abs(x) <= lim && std::abs(y) <= lim && std::abs(z) <= lim)) {
        ++out.skipped;
        continue;
      }
      out.points.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    }
  }
  if (out.points.empty()) {
    out.problem = {CloudError::no_valid_point, n, 0};
    out.points.shrink_to_fit();
  }
  return out;
}

PointCloud2 encode_xyz(const Cloud& points, const Header& header) {
  PointCloud2 c;
  c.header = header;
  c.height = 1;
  c.width = static_cast<uint32_t>(points.size());
  const uint8_t f32 = static_cast<uint8_t>(PointFieldType::float32);
  c.fields = {{"x", 0, f32, 1}, {"y", 4, f32, 1}, {"z", 8, f32, 1}};
  c.is_bigendian = false;
  c.point_step = 12;
  c.row_step = 12 * c.width;
  c.data.resize(static_cast<size_t>(c.row_step));
  uint8_t* out = c.data.data();
  for (const auto& p : points) {
    std::memcpy(out, p.data(), 12);
    out += 12;
  }
  c.is_dense = true;
  return c;
}

std::string dds_topic(const std::string& ros_topic) {
  size_t i = 0;
  while (i < ros_topic.size() && ros_topic[i] == '/') ++i;
  return "rt/" + ros_topic.substr(i);
}

double to_seconds(const Time& t) { return static_cast<double>(t.sec) + static_cast<double>(t.nanosec) * 1e-9; }

Time from_seconds(double s) {
  Time t;
  if (!std::isfinite(s)) return t;
  double whole = std::floor(s);
  if (whole < -2147483648.0) whole = -2147483648.0;
  if (whole > 2147483647.0) whole = 2147483647.0;
  t.sec = static_cast<int32_t>(whole);
  double ns = std::round((s - whole) * 1e9);
  if (ns < 0) ns = 0;
  if (ns >= 1e9) ns = 999999999;
  t.nanosec = static_cast<uint32_t>(ns);
  return t;
}

}  // namespace frame::transport::ros2
