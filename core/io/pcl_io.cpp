// The one translation unit that includes PCL: .pcd/.ply writing. Reading is
// core/io/point_file.cpp, which validates every header itself (PCL's reader trusts POINTS).
#include "core/io/pcl_cloud_io.hpp"
#include "core/io/sequence.hpp"

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

namespace frame {

namespace {

pcl::PointCloud<pcl::PointXYZ> to_pcl(const Cloud& points) {
  pcl::PointCloud<pcl::PointXYZ> cloud;
  cloud.resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) cloud[i] = pcl::PointXYZ(points[i].x(), points[i].y(), points[i].z());
  cloud.width = static_cast<uint32_t>(points.size());
  cloud.height = 1;
  return cloud;
}

}  // namespace

void write_pcl_cloud_binary(const std::string& path, const Cloud& points) {
  if (pcl::io::savePCDFileBinary(path, to_pcl(points)) < 0) throw std::runtime_error(path + ": cannot write PCD");
}

void write_pcl_cloud(const std::string& path, const Cloud& points, PclEncoding encoding) {
  const auto cloud = to_pcl(points);
  int rc = -1;
  switch (encoding) {
    case PclEncoding::PcdAscii: rc = pcl::io::savePCDFileASCII(path, cloud); break;
    case PclEncoding::PcdBinary: rc = pcl::io::savePCDFileBinary(path, cloud); break;
    case PclEncoding::PcdBinaryCompressed: rc = pcl::io::savePCDFileBinaryCompressed(path, cloud); break;
    case PclEncoding::PlyAscii: rc = pcl::io::savePLYFileASCII(path, cloud); break;
    case PclEncoding::PlyBinary: rc = pcl::io::savePLYFileBinary(path, cloud); break;
  }
  if (rc < 0) throw std::runtime_error(path + ": PCL cannot write it");
}

}  // namespace frame
