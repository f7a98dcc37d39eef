#include <cmath>

#include "test_support.hpp"

namespace handoff {
namespace {

using test::TempDir;

::testing::AssertionResult throws_naming(const std::function<void()>& fn, const std::vector<std::string>& needles) {
  try {
    fn();
  } catch (const ConfigError& e) {
    const std::string message = e.what();
    for (const std::string& needle : needles) {
      if (message.find(needle) == std::string::npos) {
        return ::testing::AssertionFailure() << "message '" << message << "' lacks '" << needle << "'";
      }
    }
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure() << "no ConfigError thrown";
}

TEST(Types, OperatorRequestRoundTrip) {
  for (const char* text : {"start", "policy", "stop", "damp", "estop", "reset"}) {
    OperatorRequest request{};
    ASSERT_TRUE(parse_operator_request(text, &request)) << text;
    EXPECT_STREQ(to_string(request), text);
  }
  OperatorRequest request{};
  EXPECT_FALSE(parse_operator_request("START", &request));
  EXPECT_FALSE(parse_operator_request("", &request));
  EXPECT_STREQ(to_string(SafetyMode::kStandUp), "STAND_UP");
  EXPECT_STREQ(to_string(SafetyMode::kDamp), "DAMP");
}

TEST(RobotConfigLoad, RealG1File) {
  const RobotConfig robot = RobotConfig::load(test::robot_yaml());
  EXPECT_EQ(robot.name, "g1_29dof");
  ASSERT_EQ(robot.num_joints(), 29);
  EXPECT_EQ(robot.joints[3].name, "left_knee_joint");
  EXPECT_DOUBLE_EQ(robot.joints[3].default_pos, 0.669);
  EXPECT_EQ(robot.joint_index("right_wrist_yaw_joint"), 28);
  EXPECT_EQ(robot.joint_index("nope"), -1);
  EXPECT_EQ(robot.root_body, "pelvis");
  EXPECT_DOUBLE_EQ(robot.default_root_height, 0.76);
  EXPECT_EQ(robot.sites.at("imu"), "imu_in_pelvis");
  EXPECT_EQ(robot.bodies.at("torso"), "torso_link");
  ASSERT_EQ(robot.payload.size(), 3u);
  EXPECT_DOUBLE_EQ(robot.payload[0].mass, 1.6);
  EXPECT_TRUE(robot.payload_enabled);
}

TEST(RobotConfigLoad, MissingFileNamesFile) {
  EXPECT_TRUE(throws_naming([] { RobotConfig::load("/nonexistent/robot.yaml"); }, {"/nonexistent/robot.yaml"}));
}

TEST(RobotConfigLoad, MissingAndIllTypedFieldsAreNamed) {
  TempDir dir;
  const std::string original = test::read_text(test::robot_yaml());
  struct Case { std::string pattern, replacement, field; };
  const std::vector<Case> cases = {
      {"name: g1_29dof\n", "", "'name'"},
      {"  kp: 99.09842777666111\n", "", "joints[1].kp"},
      {"  kd: 2.557889775413375", "  kd: fast", "joints[0].kd"},
      {"  velocity_limit: 32.0", "  velocity_limit: [1, 2]", "joints[0].velocity_limit"},
      {"  - -0.5236\n  - 2.9671\n", "  - -0.5236\n", "joints[1].pos_limit"},
      {"num_joints: 29", "num_joints: 30", "joints"},
      {"  motor_index: 2\n", "  motor_index: 5\n", "joints[2].motor_index"},
      {"  default_height: 0.76\n", "", "root.default_height"},
      {"  enabled: true\n", "  enabled: maybe\n", "payload.enabled"},
      {"    mass: 0.35\n", "", "payload.masses[1].mass"},
      {"sites:\n", "sitez:\n", "'sites'"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string file =
        dir.write("robot" + std::to_string(i) + ".yaml", test::replace_once(original, cases[i].pattern, cases[i].replacement));
    EXPECT_TRUE(throws_naming([&] { RobotConfig::load(file); }, {file, cases[i].field})) << "case " << i;
  }
}

TEST(ControllerConfigLoad, RealSimFile) {
  const ControllerConfig config = ControllerConfig::load(test::source_path("config/runtime/sim.yaml"));
  EXPECT_DOUBLE_EQ(config.tracker_rate_hz, 500.0);
  EXPECT_DOUBLE_EQ(config.command_timeout_s, 0.5);
  EXPECT_DOUBLE_EQ(config.stand_up_duration_s, 2.0);
  EXPECT_TRUE(config.auto_policy_after_stand_up);
  EXPECT_DOUBLE_EQ(config.safety.max_tilt_rad, 1.0);
  EXPECT_DOUBLE_EQ(config.safety.state_timeout_s, 0.05);
}

TEST(ControllerConfigLoad, ErrorsNameTheField) {
  TempDir dir;
  const std::string original = test::read_text(test::source_path("config/runtime/sim.yaml"));
  struct Case { std::string pattern, replacement, field; };
  const std::vector<Case> cases = {
      {"controller:", "controllers:", "'controller'"},
      {"tracker_rate_hz: 500", "tracker_rate_hz: fast", "controller.tracker_rate_hz"},
      {"tracker_rate_hz: 500", "tracker_rate_hz: -5", "controller.tracker_rate_hz"},
      {"max_tilt_rad: 1.0", "max_tilt: 1.0", "controller.safety.max_tilt"},
      {"auto_policy_after_stand_up: true", "auto_policy_after_stand_up: 3x", "controller.auto_policy_after_stand_up"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string file =
        dir.write("sim" + std::to_string(i) + ".yaml", test::replace_once(original, cases[i].pattern, cases[i].replacement));
    EXPECT_TRUE(throws_naming([&] { ControllerConfig::load(file); }, {file, cases[i].field})) << "case " << i;
  }
}

}  // namespace
}  // namespace handoff
