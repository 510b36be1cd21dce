// The `ros2:` config section: the shipped LIO-SAM and FAST-LIO examples parse and stay on
// loopback, the cross-field rule (input.source: ros2 needs ros2.enabled), and bad topic and
// frame names are errors naming the key.
#include "config/config.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

using namespace frame;
using frame::test::source_path;

namespace {

std::string reason_of(const std::string& yaml) {
  try {
    parse_config(yaml, "t.yaml");
  } catch (const ConfigError& e) {
    return e.key() + ": " + e.reason();
  }
  return "";
}

}  // namespace

TEST(Ros2Config, ExamplesParse) {
  const DaemonConfig f = load_config(source_path("config/examples/ros2_fast_lio.yaml"));
  EXPECT_EQ(f.input.source, "ros2");
  EXPECT_TRUE(f.ros2.enabled);
  EXPECT_EQ(f.ros2.cloud_topic, "/cloud_registered");
  EXPECT_EQ(f.ros2.pose_topic, "/Odometry");
  EXPECT_EQ(f.ros2.cloud_frame, "map");
  EXPECT_FALSE(f.ros2.cloud_reliable);
  EXPECT_EQ(f.transport.interfaces, std::vector<std::string>{"lo"}) << "examples stay on loopback";
  const DaemonConfig l = load_config(source_path("config/examples/ros2_lio_sam.yaml"));
  EXPECT_EQ(l.ros2.backend, "cyclonedds");
  EXPECT_EQ(l.ros2.cloud_topic, "/lio_sam/mapping/cloud_registered_raw");
  EXPECT_EQ(l.ros2.pose_topic, "/lio_sam/mapping/odometry");
  EXPECT_EQ(l.transport.interfaces, std::vector<std::string>{"lo"}) << "examples stay on loopback";
}

TEST(Ros2Config, Rules) {
  EXPECT_EQ(reason_of("input: {source: ros2}\n"), "ros2.enabled: must be true when input.source is \"ros2\"");
  EXPECT_EQ(reason_of("input: {source: ros2}\nros2: {enabled: true}\n"), "");
  EXPECT_EQ(reason_of("ros2: {backend: inproc}\n").rfind("ros2.backend: must be one of", 0), 0u);
  EXPECT_EQ(reason_of("ros2: {cloud_topic: \"\"}\n"), "ros2.cloud_topic: must not be empty");
  EXPECT_EQ(reason_of("ros2: {tf_topic: \"\"}\n"), "");  // an output may be turned off
  EXPECT_EQ(reason_of("ros2: {pose_topic: \"/a b\"}\n").rfind("ros2.pose_topic: may only contain", 0), 0u);
  EXPECT_EQ(reason_of("ros2: {pose_topic: \"/9lives\"}\n").rfind("ros2.pose_topic: must name a topic", 0), 0u);
  EXPECT_EQ(reason_of("ros2: {map_topic: \"/a//b\"}\n").rfind("ros2.map_topic: must not contain", 0), 0u);
  EXPECT_EQ(reason_of("ros2: {pose_type: twist}\n").rfind("ros2.pose_type: must be one of", 0), 0u);
  EXPECT_EQ(reason_of("ros2: {map_frame: \"a b\"}\n").rfind("ros2.map_frame: may only contain", 0), 0u);
  EXPECT_EQ(reason_of("ros2: {stamp_tolerance_s: -1}\n").rfind("ros2.stamp_tolerance_s: must be in", 0), 0u);
  EXPECT_EQ(reason_of("ros2: {domain_id: 233}\n").rfind("ros2.domain_id: must be in", 0), 0u);
  EXPECT_EQ(reason_of("ros2: {frequency: 3}\n"), "ros2.frequency: unknown key");
}

TEST(Ros2Config, RoundTrips) {
  const DaemonConfig a = load_config(source_path("config/examples/ros2_lio_sam.yaml"));
  const DaemonConfig b = parse_config(to_yaml(a), "again.yaml");
  std::string diff;
  EXPECT_TRUE(same_config(a, b, &diff)) << diff;
}
