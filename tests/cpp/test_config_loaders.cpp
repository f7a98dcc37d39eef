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
  const ControllerConfig config = RuntimeFile::load(test::source_path("config/runtime/sim.yaml")).controller;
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
      {"controller:", "controllers:", "'controllers': unknown field"},
      {"tracker_rate_hz: 500", "tracker_rate_hz: fast", "controller.tracker_rate_hz"},
      {"tracker_rate_hz: 500", "tracker_rate_hz: -5", "controller.tracker_rate_hz"},
      {"max_tilt_rad: 1.0", "max_tilt: 1.0", "controller.safety.max_tilt"},
      {"auto_policy_after_stand_up: true", "auto_policy_after_stand_up: 3x", "controller.auto_policy_after_stand_up"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string file =
        dir.write("sim" + std::to_string(i) + ".yaml", test::replace_once(original, cases[i].pattern, cases[i].replacement));
    EXPECT_TRUE(throws_naming([&] { RuntimeFile::load(file); }, {file, cases[i].field})) << "case " << i;
  }
}

TEST(RuntimeFileLoad, TheShippedFilesLoadEverySection) {
  const RuntimeFile sim = RuntimeFile::load(test::source_path("config/runtime/sim.yaml"));
  EXPECT_EQ(sim.path, test::source_path("config/runtime/sim.yaml"));
  EXPECT_EQ(sim.robot_path, "config/robots/g1_29dof.yaml");
  EXPECT_EQ(sim.policy_path, "config/policies/holosoma_g1_walk.yaml");
  EXPECT_DOUBLE_EQ(sim.controller.tracker_rate_hz, 500.0);
  EXPECT_TRUE(sim.controller.cop_filter.enabled);
  EXPECT_EQ(sim.transport.kind, "lcm");
  EXPECT_EQ(sim.transport.url, "udpm://239.255.76.67:7667?ttl=0");
  EXPECT_FALSE(sim.transport.lockstep);
  EXPECT_EQ(sim.topics.operator_request, "HANDOFF_OPERATOR");
  EXPECT_EQ(sim.realtime.priority, 80);
  EXPECT_EQ(sim.realtime.cpu, -1);
  EXPECT_EQ(sim.log.level, logging::Level::kInfo);

  const std::string dds_path = test::source_path("config/runtime/sim_dds.yaml");
#if HANDOFF_WITH_DDS
  const RuntimeFile dds = RuntimeFile::load(dds_path);
  EXPECT_EQ(dds.transport.kind, "dds");
  EXPECT_EQ(dds.transport.dds.mode_machine, 5);
  EXPECT_EQ(dds.transport.dds.peers, std::vector<std::string>{"127.0.0.1"});
  EXPECT_TRUE(dds.controller.remote.enabled);
#else
  EXPECT_TRUE(throws_naming([&] { RuntimeFile::load(dds_path); }, {dds_path, "'transport.kind'", "no DDS transport"}));
#endif
}

TEST(RuntimeFileLoad, AbsentSectionsKeepTheirStagesDefaults) {
  TempDir dir;
  const std::string file = dir.write("min.yaml", "robot: r.yaml\npolicy: p.yaml\ncontroller: {}\n");
  const RuntimeFile loaded = RuntimeFile::load(file);
  EXPECT_EQ(loaded.robot_path, "r.yaml");  // existence is the runtime's check, not the loader's
  EXPECT_DOUBLE_EQ(loaded.controller.tracker_rate_hz, ControllerConfig{}.tracker_rate_hz);
  EXPECT_EQ(loaded.transport.kind, "lcm");
  EXPECT_EQ(loaded.transport.url, lcm_transport::kDefaultLcmUrl);
  EXPECT_FALSE(loaded.transport.lockstep);
  EXPECT_EQ(loaded.transport.dds.mode_machine, dds_transport::DdsConfig{}.mode_machine);
  EXPECT_EQ(loaded.topics.command, lcm_transport::LcmTopics{}.command);
  EXPECT_EQ(loaded.realtime.priority, 0);
  EXPECT_EQ(loaded.realtime.cpu, -1);
  EXPECT_DOUBLE_EQ(loaded.log.status_interval_s, 10.0);

  EXPECT_TRUE(throws_naming([&] { RuntimeFile::load(dir.write("a.yaml", "policy: p.yaml\ncontroller: {}\n")); },
                            {"field 'robot': missing"}));
  EXPECT_TRUE(throws_naming([&] { RuntimeFile::load(dir.write("b.yaml", "robot: r.yaml\npolicy: p.yaml\n")); },
                            {"field 'controller': missing"}));
  EXPECT_TRUE(throws_naming([&] { RuntimeFile::load(dir.write("c.yaml", "- robot\n")); },
                            {"field '(top level)': expected a mapping of sections"}));
}

TEST(RuntimeFileLoad, UnknownKeysAndWrongTypesNameTheField) {
  TempDir dir;
  const std::string sim = test::read_text(test::source_path("config/runtime/sim.yaml"));
  const std::string dds = test::read_text(test::source_path("config/runtime/sim_dds.yaml"));
  struct Case { const std::string* base; std::string pattern, replacement, message; };
  const std::vector<Case> cases = {
      {&sim, "loop:", "loops:", "field 'loops': unknown field (known: robot, policy, controller, transport"},
      {&sim, "  lockstep: false", "  lockstep: false\n  lockstepp: true",
       "field 'transport.lockstepp': unknown field (known: kind, url, lockstep, dds)"},
      {&sim, "  telemetry: HANDOFF_TELEMETRY", "  telemetri: HANDOFF_TELEMETRY", "field 'topics.telemetri': unknown field"},
      {&sim, "  cpu: -1", "  cpus: -1", "field 'loop.cpus': unknown field (known: realtime_priority, cpu)"},
      {&sim, "    delta: 0.02", "    deltaa: 0.02", "field 'controller.cop_filter.deltaa': unknown field"},
      {&dds, "    domain: 0", "    domian: 0", "field 'transport.dds.domian': unknown field"},
      {&sim, "  lockstep: false", "  lockstep: sometimes", "field 'transport.lockstep': expected true/false, got 'sometimes'"},
      {&sim, "  kind: lcm", "  kind: serial", "field 'transport.kind': must be 'lcm' or 'dds', got 'serial'"},
      {&sim, "  cpu: -1", "  cpu: first", "field 'loop.cpu': expected an integer, got 'first'"},
      {&sim, "  realtime_priority: 80", "  realtime_priority: 100", "field 'loop.realtime_priority': must be 0"},
      {&sim, "  command: HANDOFF_COMMAND", "  command: [a, b]", "field 'topics.command': expected a string"},
      {&sim, "  command: HANDOFF_COMMAND", "  command: ''", "field 'topics.command': empty topic name"},
      {&sim, "robot: config/robots/g1_29dof.yaml", "robot: [a]", "field 'robot': expected a string"},
      {&sim, "loop:\n", "log:\n  level: loud\nloop:\n", "field 'log.level': must be err, warning, notice, info or debug"},
      {&sim, "loop:\n", "log:\n  status_interval_s: -1\nloop:\n", "field 'log.status_interval_s': must be >= 0"},
      {&dds, "    mode_machine: 5", "    mode_machine: 300", "field 'transport.dds.mode_machine': is required"},
      {&dds, "    peers: \\[\"127.0.0.1\"\\]", "    peers: []", "field 'transport.dds.peers': without multicast"},
      {&dds, "    interface: lo", "    interface: lo\n    config_file: ''", "field 'transport.dds.config_file': empty path"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string file =
        dir.write("rt" + std::to_string(i) + ".yaml", test::replace_once(*cases[i].base, cases[i].pattern, cases[i].replacement));
    std::vector<std::string> needles = {file + ": " + cases[i].message};
#if !HANDOFF_WITH_DDS
    // Without the DDS transport sim_dds.yaml stops at its kind; the dds cases are for DDS builds.
    if (cases[i].base == &dds) continue;
#endif
    EXPECT_TRUE(throws_naming([&] { RuntimeFile::load(file); }, needles)) << "case " << i;
  }
}

}  // namespace
}  // namespace handoff
