// Thin wrappers over PCL's readers and writers, so that PCL's headers stay in one file.
#pragma once

#include "core/common/types.hpp"

#include <string>

namespace frame {

// Throws InputError naming the file when PCL cannot read it.
Cloud read_pcl_cloud(const std::string& path, bool ply);
// Writes a binary PCD (callers make it atomic).
void write_pcl_cloud_binary(const std::string& path, const Cloud& points);

}  // namespace frame
