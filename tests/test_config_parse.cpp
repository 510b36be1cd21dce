// The robot config: defaults.yaml equals the built-in defaults, the examples parse, and
// every error names the file, the key and the reason.
#include "config/config.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <unistd.h>
#include <fstream>

using frame::ConfigError;
using frame::DaemonConfig;
using frame::parse_config;
using frame::test::source_path;

namespace {

// Runs parse_config and returns the error message ("" when it parsed).
std::string error_of(const std::string& yaml) {
  try {
    parse_config(yaml, "robot.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ConfigDefaults, DefaultsFileEqualsBuiltIn) {
  const DaemonConfig from_file = frame::load_config(source_path("config/defaults.yaml"));
  std::string diff;
  EXPECT_TRUE(frame::same_config(from_file, DaemonConfig{}, &diff))
      << "config/defaults.yaml differs from the built-in defaults at " << diff;
}

TEST(ConfigDefaults, EmptyDocumentIsDefaults) {
  std::string diff;
  EXPECT_TRUE(frame::same_config(parse_config("", "empty.yaml"), DaemonConfig{}, &diff)) << diff;
}

TEST(ConfigDefaults, NetworkDefaultsToLoopback) {
  const DaemonConfig c;
  ASSERT_EQ(c.transport.interfaces.size(), 1u);
  EXPECT_EQ(c.transport.interfaces[0], "lo");
}

TEST(ConfigExamples, ThreeRobotExampleParses) {
  std::set<std::string> ids;
  for (int i = 1; i <= 3; ++i) {
    const auto c = frame::load_config(source_path("config/examples/robot" + std::to_string(i) + ".yaml"));
    ids.insert(c.robot_id);
    EXPECT_EQ(c.input.source, "replay");
    EXPECT_EQ(c.transport.interfaces, std::vector<std::string>{"lo"}) << "examples stay on loopback";
    EXPECT_TRUE(c.transport.subscribe_keyframes == false);
  }
  EXPECT_EQ(ids.size(), 3u) << "the example robots need distinct ids";
}

TEST(ConfigParse, ValuesAreApplied) {
  const auto c = parse_config(R"(
robot_id: spot-2
network: {backend: cyclonedds, domain_id: 17, interfaces: [eth0, wlan0], peers: [10.0.0.2]}
input: {source: dds}
sphere: {r: 15}
gicp: {max_iterations: 12}
verify: {min_inlier_ratio: 0.6}
daemon: {compose: false, submap_retries: 0}
)",
                              "robot.yaml");
  EXPECT_EQ(c.robot_id, "spot-2");
  EXPECT_EQ(c.transport.backend, "cyclonedds");
  EXPECT_EQ(c.transport.domain_id, 17);
  EXPECT_EQ(c.transport.interfaces.size(), 2u);
  EXPECT_EQ(c.transport.peers.at(0), "10.0.0.2");
  EXPECT_TRUE(c.transport.subscribe_keyframes) << "input.source dds listens on frame/keyframes";
  EXPECT_EQ(c.transport.participant_name, "framed-spot-2");
  EXPECT_DOUBLE_EQ(c.merge.sphere.r, 15.0);
  EXPECT_EQ(c.merge.gicp.max_iterations, 12);
  EXPECT_DOUBLE_EQ(c.merge.verify.min_inlier_ratio, 0.6);
  EXPECT_FALSE(c.daemon.compose);
  EXPECT_EQ(c.daemon.submap_retries, 0);
}

TEST(ConfigParse, ReplayRangeAndRelativePaths) {
  const auto c = parse_config("input: {source: replay, sequence: seq/a, first: 3, last: 40}\nstate_dir: st\n",
                              "robot.yaml", "/etc/frame");
  EXPECT_EQ(c.input.sequence, "/etc/frame/seq/a");
  EXPECT_EQ(c.state_dir, "/etc/frame/st");
  EXPECT_EQ(c.input.first, 3u);
  EXPECT_EQ(c.input.last, 40u);
}

TEST(ConfigParse, RoundTripsThroughYaml) {
  auto c = parse_config("robot_id: a\nsphere: {r: 7.5}\ninput: {last: 12}\n", "robot.yaml");
  const auto again = parse_config(frame::to_yaml(c), "again.yaml");
  std::string diff;
  EXPECT_TRUE(frame::same_config(c, again, &diff)) << diff;
}

TEST(ConfigErrors, UnknownKeyNamesFileAndKey) {
  EXPECT_EQ(error_of("robot_idd: x\n"), "robot.yaml: robot_idd: unknown key");
  EXPECT_EQ(error_of("gicp: {max_iteration: 3}\n"), "robot.yaml: gicp.max_iteration: unknown key");
}

TEST(ConfigErrors, BadValuesNameTheReason) {
  EXPECT_NE(error_of("network: {domain_id: 300}\n").find("robot.yaml: network.domain_id: must be in [0, 232]"),
            std::string::npos);
  EXPECT_NE(error_of("network: {backend: zenoh}\n").find("network.backend: must be one of"), std::string::npos);
  EXPECT_NE(error_of("sphere: {r: ten}\n").find("sphere.r: expected a number, got \"ten\""), std::string::npos);
  EXPECT_NE(error_of("sphere: {r: -1}\n").find("sphere.r: must be in"), std::string::npos);
  EXPECT_NE(error_of("gicp: {max_iterations: 2.5}\n").find("gicp.max_iterations: expected an integer"),
            std::string::npos);
  EXPECT_NE(error_of("daemon: {compose: maybe}\n").find("daemon.compose: expected true or false"),
            std::string::npos);
  EXPECT_NE(error_of("robot_id: \"a b\"\n").find("robot_id: may only contain"), std::string::npos);
  EXPECT_NE(error_of("network: {interfaces: lo}\n").find("network.interfaces: expected a list"),
            std::string::npos);
  EXPECT_NE(error_of("sphere: 3\n").find("robot.yaml: sphere: must be a mapping"), std::string::npos);
}

TEST(ConfigErrors, CrossFieldRules) {
  EXPECT_EQ(error_of("input: {source: replay}\n"),
            "robot.yaml: input.sequence: required when input.source is \"replay\"");
  EXPECT_NE(error_of("input: {first: 5, last: 5}\n").find("input.last: must be greater"), std::string::npos);
}

TEST(ConfigErrors, SyntaxErrorNamesFileAndLine) {
  const std::string e = error_of("robot_id: a\nsphere: {r: 3\n");
  EXPECT_NE(e.find("robot.yaml: not valid YAML (line"), std::string::npos) << e;
}

TEST(ConfigErrors, MissingFileIsNamed) {
  try {
    frame::load_config("/nonexistent/robot.yaml");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "/nonexistent/robot.yaml: cannot read the file");
  }
}

TEST(ConfigMerge, LoadMergeConfigTakesTheMergePart) {
  const auto dir = std::filesystem::temp_directory_path() / ("frame_cfg_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = (dir / "m.yaml").string();
  std::ofstream(path) << "robot_id: x\nsphere: {r: 20}\nverify: {max_rmse_m: 0.3, wide_conditioning: false}\n";
  const frame::MergeConfig m = frame::load_merge_config(path);
  EXPECT_DOUBLE_EQ(m.sphere.r, 20.0);
  EXPECT_DOUBLE_EQ(m.verify.max_rmse_m, 0.3);
  EXPECT_FALSE(m.verify.wide_conditioning) << "the key reaches the merge (default true)";
  std::filesystem::remove_all(dir);
}
