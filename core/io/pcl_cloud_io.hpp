// A thin wrapper over PCL's PCD/PLY writers, so that PCL's headers stay in one file.
// Reading is core/io/point_file.hpp (validated, no PCL).
#pragma once

#include "core/common/types.hpp"

#include <string>

namespace frame {

// Writes a binary PCD (callers make it atomic).
void write_pcl_cloud_binary(const std::string& path, const Cloud& points);

// PCL's own encodings, so that the tests check the reader against the files PCL writes.
enum class PclEncoding { PcdAscii, PcdBinary, PcdBinaryCompressed, PlyAscii, PlyBinary };
void write_pcl_cloud(const std::string& path, const Cloud& points, PclEncoding encoding);

}  // namespace frame
