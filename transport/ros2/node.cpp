#include "transport/ros2/node.hpp"

#include <stdexcept>

namespace frame::transport::ros2 {

#ifdef FRAME_ROS2_HAVE_FASTDDS
std::unique_ptr<Node> make_fastdds_node(const NodeConfig& config);
std::vector<std::string> fastdds_type_names();
#endif
#ifdef FRAME_ROS2_HAVE_CYCLONEDDS
std::unique_ptr<Node> make_cyclone_node(const NodeConfig& config);
std::vector<std::string> cyclone_type_names();
#endif

std::vector<std::string> registered_type_names(const std::string& backend) {
#ifdef FRAME_ROS2_HAVE_FASTDDS
  if (backend == "fastdds") return fastdds_type_names();
#endif
#ifdef FRAME_ROS2_HAVE_CYCLONEDDS
  if (backend == "cyclonedds") return cyclone_type_names();
#endif
  throw std::invalid_argument("ros2: backend \"" + backend + "\" is not built (fastdds, cyclonedds)");
}

bool have_backend(const std::string& b) {
#ifdef FRAME_ROS2_HAVE_FASTDDS
  if (b == "fastdds") return true;
#endif
#ifdef FRAME_ROS2_HAVE_CYCLONEDDS
  if (b == "cyclonedds") return true;
#endif
  return false;
}

std::unique_ptr<Node> make_node(const NodeConfig& config) {
#ifdef FRAME_ROS2_HAVE_FASTDDS
  if (config.backend == "fastdds") return make_fastdds_node(config);
#endif
#ifdef FRAME_ROS2_HAVE_CYCLONEDDS
  if (config.backend == "cyclonedds") return make_cyclone_node(config);
#endif
  throw std::invalid_argument("ros2: backend \"" + config.backend + "\" is not built (fastdds, cyclonedds)");
}

}  // namespace frame::transport::ros2
