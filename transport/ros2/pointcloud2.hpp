// sensor_msgs/PointCloud2 <-> FRAME's Cloud. Pure: no DDS, no threads, no logging.
//
// Decoding reads x, y and z found by name in `fields` (float32 or float64, any offset inside
// the point), with any point_step and row_step, in either byte order, organised (height > 1)
// or not. Points with a non-finite or absurd coordinate are skipped and counted (organised
// clouds mark missing returns with NaN); every other field (intensity, ring, time, ...) is
// ignored. A cloud that cannot be read is a CloudProblem, never an exception or a crash, and
// every size is checked, in 64 bits, against the data actually present before anything is
// allocated: the message comes from the network.
#pragma once

#include "core/common/types.hpp"
#include "transport/ros2/ros2_msgs.hpp"

#include <cstdint>

namespace frame::transport::ros2 {

// Bounds on what a cloud may claim. A 128-beam, 2048-column LiDAR gives 262144 points a
// scan; the default allows 16 of those in one message, no more.
struct CloudLimits {
  uint64_t max_points = 1u << 22;  // width * height
  uint32_t max_fields = 64;        // a real driver sends 4 to 10
  // |coordinate| beyond this is no LiDAR return (m): the point is skipped as invalid.
  double max_abs_coordinate_m = 1e5;
};

enum class CloudError {
  none,
  too_many_fields,      // value: fields.size(), limit: max_fields
  missing_field,        // value: 0 = x, 1 = y, 2 = z
  unsupported_type,     // value: the PointField datatype (only 7 float32, 8 float64); limit: axis
  field_outside_point,  // value: offset + size of the field, limit: point_step
  zero_point_step,
  too_many_points,      // value: width * height, limit: max_points
  row_step_too_small,   // value: row_step, limit: width * point_step
  data_too_short,       // value: data.size(), limit: the bytes width, height and steps need
  data_too_long,        // value: data.size(), limit: the bytes needed (a mismatch, not padding)
  empty,                // width * height == 0
  no_valid_point,       // value: points in the cloud; every one was NaN or out of range
};
const char* to_string(CloudError e);

struct CloudProblem {
  CloudError error = CloudError::none;
  uint64_t value = 0;
  uint64_t limit = 0;
  bool ok() const { return error == CloudError::none; }
};

struct DecodedCloud {
  CloudProblem problem;  // ok(): `points` holds every valid point, in row-major order
  Cloud points;
  uint64_t skipped = 0;  // points with a non-finite or out-of-range coordinate
};

DecodedCloud decode_xyz(const PointCloud2& cloud, const CloudLimits& limits = {});

// An unorganised little-endian cloud of float32 x, y, z (point_step 12): the merged map.
PointCloud2 encode_xyz(const Cloud& points, const Header& header);

}  // namespace frame::transport::ros2
