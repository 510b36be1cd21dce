// Writing a cloud as a binary PCD (fields x y z, float32), byte for byte the file PCL's
// pcl::io::savePCDFileBinary writes for a pcl::PointXYZ cloud, without PCL. `frame` links
// no PCL library through it: PCL's io library pulls in VTK, Qt and OpenNI, some 70 shared
// libraries bound at load time, and loading them is most of the command's process start.
// PCL's writers stay where the tests need PCL's files (core/io/pcl_cloud_io.hpp).
#pragma once

#include "core/common/types.hpp"

#include <string>

namespace frame {

// The whole file: header, then x y z of each point (non-finite points too, as PCL writes them).
std::string encode_pcd_binary(const Cloud& points);

}  // namespace frame
