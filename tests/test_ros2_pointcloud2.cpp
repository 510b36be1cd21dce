// sensor_msgs/PointCloud2 decoding at the byte level: the layouts ROS 2 drivers and SLAMs
// send (float64 xyz, padding between fields, big-endian, organised with NaN holes, a
// point_step larger than the fields), and clouds that must be refused with their reason
// (truncated data, absurd width*height, missing or unsupported fields) without allocating
// what they claim.
#include "transport/ros2/pointcloud2.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

using namespace frame;
using namespace frame::transport::ros2;

namespace {

constexpr uint8_t kF32 = 7, kF64 = 8, kU16 = 4;

// Writes `v` at `p` as a float32 or float64, in the given byte order.
void put(uint8_t* p, double v, bool is_double, bool big_endian) {
  uint8_t b[8];
  size_t n;
  if (is_double) {
    std::memcpy(b, &v, 8);
    n = 8;
  } else {
    const float f = static_cast<float>(v);
    std::memcpy(b, &f, 4);
    n = 4;
  }
  if (big_endian)
    for (size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
  std::memcpy(p, b, n);
}

struct Layout {
  uint32_t ox = 0, oy = 4, oz = 8;
  bool is_double = false;
  uint32_t point_step = 16;
  bool big_endian = false;
  uint32_t height = 1;
  uint32_t row_pad = 0;  // bytes after each row
};

// A cloud of `pts` (row-major, width = pts.size() / height) in `l`, with an intensity
// (float32) and a ring (uint16) field put where there is room, to be ignored.
PointCloud2 make(const std::vector<Eigen::Vector3d>& pts, const Layout& l) {
  PointCloud2 c;
  c.header.frame_id = "lidar";
  c.height = l.height;
  c.width = static_cast<uint32_t>(pts.size() / l.height);
  const uint8_t t = l.is_double ? kF64 : kF32;
  c.fields = {{"x", l.ox, t, 1}, {"y", l.oy, t, 1}, {"z", l.oz, t, 1}};
  c.is_bigendian = l.big_endian;
  c.point_step = l.point_step;
  c.row_step = c.width * l.point_step + l.row_pad;
  c.data.assign(static_cast<size_t>(c.row_step) * c.height, 0xAB);  // garbage in the padding
  for (size_t i = 0; i < pts.size(); ++i) {
    const size_t r = i / c.width, k = i % c.width;
    uint8_t* p = c.data.data() + r * c.row_step + k * c.point_step;
    put(p + l.ox, pts[i].x(), l.is_double, l.big_endian);
    put(p + l.oy, pts[i].y(), l.is_double, l.big_endian);
    put(p + l.oz, pts[i].z(), l.is_double, l.big_endian);
  }
  return c;
}

std::vector<Eigen::Vector3d> some_points(int n) {
  std::vector<Eigen::Vector3d> v;
  for (int i = 0; i < n; ++i) v.emplace_back(0.5 * i - 3.25, std::sin(i) * 10.0, -1.0 + 0.01 * i);
  return v;
}

void expect_points(const DecodedCloud& d, const std::vector<Eigen::Vector3d>& want, double tol = 1e-5) {
  ASSERT_TRUE(d.problem.ok()) << to_string(d.problem.error) << " value " << d.problem.value << " limit " << d.problem.limit;
  ASSERT_EQ(d.points.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) {
    EXPECT_NEAR(d.points[i].x(), want[i].x(), tol) << i;
    EXPECT_NEAR(d.points[i].y(), want[i].y(), tol) << i;
    EXPECT_NEAR(d.points[i].z(), want[i].z(), tol) << i;
  }
}

}  // namespace

TEST(Ros2PointCloud2, Float32PackedWithIntensity) {
  const auto pts = some_points(50);
  Layout l;  // x y z at 0 4 8, intensity at 12: the PCL PointXYZI layout
  PointCloud2 c = make(pts, l);
  c.fields.push_back({"intensity", 12, kF32, 1});
  expect_points(decode_xyz(c), pts);
}

TEST(Ros2PointCloud2, Float64Xyz) {
  auto pts = some_points(40);
  pts[3] = {1234.123456789, -0.000001234, 98.7654321};  // beyond float32's resolution at the source
  Layout l;
  l.is_double = true;
  l.ox = 0, l.oy = 8, l.oz = 16, l.point_step = 24;
  const DecodedCloud d = decode_xyz(make(pts, l));
  expect_points(d, pts, 1e-3);
  EXPECT_FLOAT_EQ(d.points[3].x(), static_cast<float>(1234.123456789));
}

TEST(Ros2PointCloud2, PaddingBetweenFieldsAndFieldsOutOfOrder) {
  const auto pts = some_points(33);
  Layout l;
  // z first, then 4 bytes of padding, y, a ring (uint16) and padding, x last: found by name.
  l.oz = 0, l.oy = 8, l.ox = 20, l.point_step = 32;
  PointCloud2 c = make(pts, l);
  c.fields.push_back({"ring", 12, kU16, 1});
  c.fields.push_back({"time", 24, kF32, 1});
  expect_points(decode_xyz(c), pts);
}

TEST(Ros2PointCloud2, BigEndianFloat32AndFloat64) {
  const auto pts = some_points(21);
  Layout l;
  l.big_endian = true;
  expect_points(decode_xyz(make(pts, l)), pts);
  l.is_double = true;
  l.ox = 0, l.oy = 8, l.oz = 16, l.point_step = 32;
  expect_points(decode_xyz(make(pts, l)), pts);
  // The same bytes read as little-endian are not these points: the flag is what is honoured.
  PointCloud2 c = make(pts, l);
  c.is_bigendian = false;
  const DecodedCloud wrong = decode_xyz(c);
  bool differs = !wrong.problem.ok() || wrong.points.size() != pts.size();
  for (size_t i = 0; !differs && i < pts.size(); ++i) differs = std::abs(wrong.points[i].x() - pts[i].x()) > 1e-3;
  EXPECT_TRUE(differs);
}

TEST(Ros2PointCloud2, OrganisedWithNanHolesAndRowPadding) {
  // 4 rows ("beams") of 8 columns; every third return missing (NaN), one infinity, one absurd.
  auto pts = some_points(32);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<Eigen::Vector3d> want;
  for (size_t i = 0; i < pts.size(); ++i) {
    if (i % 3 == 0) pts[i] = {nan, nan, nan};
    else if (i == 7) pts[i].y() = std::numeric_limits<double>::infinity();
    else if (i == 8) pts[i].z() = 1e9;
    else want.push_back(pts[i]);
  }
  Layout l;
  l.height = 4;
  l.row_pad = 12;
  const DecodedCloud d = decode_xyz(make(pts, l));
  expect_points(d, want);
  EXPECT_EQ(d.skipped, pts.size() - want.size());
}

TEST(Ros2PointCloud2, PointStepLargerThanTheFields) {
  const auto pts = some_points(17);
  Layout l;
  l.point_step = 48;  // x y z then 36 bytes of other fields (normals, curvature: FAST-LIO)
  expect_points(decode_xyz(make(pts, l)), pts);
}

TEST(Ros2PointCloud2, TruncatedDataIsRefused) {
  const auto pts = some_points(10);
  PointCloud2 c = make(pts, Layout{});
  c.data.resize(c.data.size() - 1);
  const DecodedCloud d = decode_xyz(c);
  EXPECT_EQ(d.problem.error, CloudError::data_too_short);
  EXPECT_EQ(d.problem.value, 159u);
  EXPECT_EQ(d.problem.limit, 160u);
  EXPECT_TRUE(d.points.empty());
  // Organised: every row but the last needs its row_step.
  Layout l;
  l.height = 2;
  l.row_pad = 8;
  PointCloud2 o = make(pts, l);
  o.data.resize(o.row_step + 5 * 16 - 1);
  EXPECT_EQ(decode_xyz(o).problem.error, CloudError::data_too_short);
}

TEST(Ros2PointCloud2, AbsurdSizesAreRefusedBeforeAllocating) {
  PointCloud2 c = make(some_points(4), Layout{});
  c.width = 0xFFFFFFFFu;
  c.height = 0xFFFFFFFFu;  // 1.8e19 points claimed with 64 bytes of data
  c.row_step = 0xFFFFFFFFu;
  DecodedCloud d = decode_xyz(c);
  EXPECT_EQ(d.problem.error, CloudError::too_many_points);
  EXPECT_EQ(d.problem.limit, CloudLimits{}.max_points);
  EXPECT_EQ(d.points.capacity(), 0u);
  // Under the point limit but more than the data: refused as too short, nothing reserved.
  c.width = 1000000;
  c.height = 1;
  d = decode_xyz(c);
  EXPECT_EQ(d.problem.error, CloudError::data_too_short);
  EXPECT_EQ(d.points.capacity(), 0u);
  // row_step smaller than a row of an organised cloud.
  PointCloud2 o = make(some_points(8), Layout{});
  o.height = 2;
  o.width = 4;
  o.row_step = 63;
  EXPECT_EQ(decode_xyz(o).problem.error, CloudError::row_step_too_small);
  // More data than the sizes describe.
  PointCloud2 l = make(some_points(8), Layout{});
  l.data.resize(l.data.size() + 16);
  EXPECT_EQ(decode_xyz(l).problem.error, CloudError::data_too_long);
}

TEST(Ros2PointCloud2, FieldsThatCannotBeRead) {
  const auto pts = some_points(5);
  PointCloud2 c = make(pts, Layout{});
  c.fields.erase(c.fields.begin() + 1);  // no y
  DecodedCloud d = decode_xyz(c);
  EXPECT_EQ(d.problem.error, CloudError::missing_field);
  EXPECT_EQ(d.problem.value, 1u);
  c = make(pts, Layout{});
  c.fields[2].datatype = kU16;  // z as uint16
  d = decode_xyz(c);
  EXPECT_EQ(d.problem.error, CloudError::unsupported_type);
  EXPECT_EQ(d.problem.value, kU16);
  c = make(pts, Layout{});
  c.fields[2].offset = 14;  // z would end at 18 > point_step 16
  d = decode_xyz(c);
  EXPECT_EQ(d.problem.error, CloudError::field_outside_point);
  EXPECT_EQ(d.problem.value, 18u);
  EXPECT_EQ(d.problem.limit, 16u);
  c = make(pts, Layout{});
  c.fields[0].offset = 0xFFFFFFFEu;  // offset + 4 overflows 32 bits: still refused
  EXPECT_EQ(decode_xyz(c).problem.error, CloudError::field_outside_point);
  c = make(pts, Layout{});
  c.point_step = 0;
  EXPECT_EQ(decode_xyz(c).problem.error, CloudError::zero_point_step);
  c = make(pts, Layout{});
  c.fields.resize(1000, PointField{"pad", 0, kF32, 1});
  EXPECT_EQ(decode_xyz(c).problem.error, CloudError::too_many_fields);
}

TEST(Ros2PointCloud2, EmptyAndAllInvalid) {
  PointCloud2 c = make({}, Layout{});
  EXPECT_EQ(decode_xyz(c).problem.error, CloudError::empty);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  c = make({{nan, 0, 0}, {0, nan, 0}}, Layout{});
  const DecodedCloud d = decode_xyz(c);
  EXPECT_EQ(d.problem.error, CloudError::no_valid_point);
  EXPECT_EQ(d.skipped, 2u);
}

TEST(Ros2PointCloud2, EncodeRoundTrips) {
  Cloud pts;
  for (const auto& p : some_points(100)) pts.push_back(p.cast<float>());
  Header h{Time{12, 500}, "robot1/map"};
  const PointCloud2 c = encode_xyz(pts, h);
  EXPECT_EQ(c.header.frame_id, "robot1/map");
  EXPECT_EQ(c.point_step, 12u);
  EXPECT_EQ(c.row_step, 1200u);
  EXPECT_EQ(c.data.size(), 1200u);
  ASSERT_EQ(c.fields.size(), 3u);
  EXPECT_EQ(c.fields[2].name, "z");
  EXPECT_EQ(c.fields[2].offset, 8u);
  const DecodedCloud d = decode_xyz(c);
  ASSERT_TRUE(d.problem.ok());
  ASSERT_EQ(d.points.size(), pts.size());
  for (size_t i = 0; i < pts.size(); ++i) EXPECT_EQ(d.points[i], pts[i]);
}

TEST(Ros2Names, TopicsAndStamps) {
  EXPECT_EQ(dds_topic("/tf_static"), "rt/tf_static");
  EXPECT_EQ(dds_topic("cloud_registered"), "rt/cloud_registered");
  EXPECT_EQ(dds_topic("/lio_sam/mapping/odometry"), "rt/lio_sam/mapping/odometry");
  const Time t = from_seconds(1700000000.25);
  EXPECT_EQ(t.sec, 1700000000);
  EXPECT_EQ(t.nanosec, 250000000u);
  EXPECT_NEAR(to_seconds(t), 1700000000.25, 1e-6);
  EXPECT_EQ(from_seconds(std::numeric_limits<double>::quiet_NaN()).sec, 0);
}
