// The one translation unit that includes PCL: .pcd and .ply reading and .pcd writing.
#include "core/io/pcl_cloud_io.hpp"
#include "core/io/sequence.hpp"

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

namespace frame {

Cloud read_pcl_cloud(const std::string& path, bool ply) {
  pcl::PointCloud<pcl::PointXYZ> cloud;
  pcl::PCDReader pcd;
  pcl::PLYReader plyr;
  const int rc = ply ? plyr.read(path, cloud) : pcd.read(path, cloud);
  if (rc < 0) throw InputError(path + ": not a readable " + (ply ? "PLY" : "PCD") + " point cloud");
  Cloud out;
  out.reserve(cloud.size());
  for (const auto& p : cloud.points)
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) out.emplace_back(p.x, p.y, p.z);
  return out;
}

void write_pcl_cloud_binary(const std::string& path, const Cloud& points) {
  pcl::PointCloud<pcl::PointXYZ> cloud;
  cloud.resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) cloud[i] = pcl::PointXYZ(points[i].x(), points[i].y(), points[i].z());
  cloud.width = static_cast<uint32_t>(points.size());
  cloud.height = 1;
  if (pcl::io::savePCDFileBinary(path, cloud) < 0) throw std::runtime_error(path + ": cannot write PCD");
}

}  // namespace frame
