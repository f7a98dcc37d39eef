// The fault monitor alone (each fault, its reason, hysteresis, link-reported inputs),
// its reactions through the Controller (hold / damp / passive), the YAML validation of
// controller.safety and controller.remote, and the wireless remote's button map.
#include <cmath>
#include <string>
#include <vector>

#include "safety/fault_monitor.hpp"
#include "safety/remote_map.hpp"
#include "controller_fixture.hpp"
#include "test_support.hpp"
#if HANDOFF_WITH_DDS
#include "transport/dds/dds_conversions.hpp"
#endif

namespace handoff {
namespace {

constexpr int64_t kPeriodNs = 2'000'000;

class FaultMonitorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    robot = RobotConfig::load(test::robot_yaml());
    thresholds = SafetyThresholds{};
    state = test::standing_state(robot);
    monitor.configure(robot, thresholds);
    monitor.reset(0);
  }
  void reconfigure() {
    monitor.configure(robot, thresholds);
    monitor.reset(now);
  }
  // One check on a fresh state; returns the reasons that rose.
  std::vector<RaisedFault> tick(int64_t advance_ns = kPeriodNs, bool fresh = true) {
    now += advance_ns;
    if (fresh) {
      state.time_ns = now;
      ++state.tick;
    }
    inputs.now_ns = now;
    monitor.check(state, inputs);
    std::vector<RaisedFault> out;
    RaisedFault f;
    while (monitor.pop_raised(&f)) out.push_back(f);
    return out;
  }
  static bool has(const std::vector<RaisedFault>& v, FaultId id, const std::string& text = "") {
    for (const auto& f : v) {
      if (f.id == id && f.reason.find(text) != std::string::npos) return true;
    }
    return false;
  }
  void motors_reported() {
    state.health.resize_motors(robot.num_joints());
    for (double& t : state.health.motor_temperature) t = 40.0;
  }

  RobotConfig robot;
  SafetyThresholds thresholds;
  RobotState state;
  FaultMonitor monitor;
  FaultInputs inputs;
  int64_t now = 0;
};

TEST_F(FaultMonitorTest, HealthyStandingStateRaisesNothing) {
  for (int i = 0; i < 100; ++i) EXPECT_TRUE(tick().empty());
  EXPECT_TRUE(monitor.blocking_start().empty());
  EXPECT_TRUE(monitor.blocking_policy().empty());
}

TEST_F(FaultMonitorTest, OrientationRisesOnceWithReasonAndReaction) {
  tick();
  state.imu.quat_wxyz = {std::cos(0.6), std::sin(0.6), 0.0, 0.0};  // 1.2 rad roll
  auto raised = tick();
  ASSERT_EQ(raised.size(), 1u);
  EXPECT_EQ(raised[0].id, FaultId::kOrientation);
  EXPECT_EQ(raised[0].reaction, FaultReaction::kDamp);
  EXPECT_NE(raised[0].reason.find("tilt 1.200 rad > 1.000 rad [orientation -> damp]"), std::string::npos)
      << raised[0].reason;
  EXPECT_TRUE(tick().empty()) << "an active fault is raised once, not every tick";
  EXPECT_NE(monitor.blocking_start().find("tilt"), std::string::npos);
  state.imu.quat_wxyz = {1.0, 0.0, 0.0, 0.0};
  tick();
  EXPECT_FALSE(monitor.active(FaultId::kOrientation));
  EXPECT_TRUE(monitor.blocking_start().empty());
}

TEST_F(FaultMonitorTest, JointVelocityAndAngularVelocity) {
  tick();
  state.dq[3] = 1.6 * robot.joints[3].velocity_limit;
  EXPECT_TRUE(has(tick(), FaultId::kJointVelocity, "joint 'left_knee_joint' velocity"));
  state.dq[3] = 0.0;
  state.imu.gyro = {6.0, 6.0, 6.0};  // |w| = 10.4 > 10
  EXPECT_TRUE(has(tick(), FaultId::kAngularVelocity, "base angular velocity 10.39 rad/s > 10.00 rad/s"));
}

TEST_F(FaultMonitorTest, NonFiniteStateSkipsTheOtherStateChecks) {
  tick();
  state.q[0] = std::nan("");
  state.imu.quat_wxyz = {std::cos(0.6), std::sin(0.6), 0.0, 0.0};
  auto raised = tick();
  ASSERT_EQ(raised.size(), 1u);
  EXPECT_EQ(raised[0].id, FaultId::kNonFinite);
  EXPECT_NE(raised[0].reason.find("non-finite state: joint"), std::string::npos);
}

TEST_F(FaultMonitorTest, StaleStateAndLostConnection) {
  tick();
  // The state stops changing: stale after state_timeout_s, lost after lost_connection_s.
  bool stale = false, lost = false;
  int stale_at = -1, lost_at = -1;
  for (int i = 1; i <= 60; ++i) {
    auto raised = tick(kPeriodNs, false);
    if (has(raised, FaultId::kStaleState, "stale state")) stale = true, stale_at = i;
    if (has(raised, FaultId::kLostConnection, "lost connection: no new robot state")) lost = true, lost_at = i;
  }
  EXPECT_TRUE(stale && lost);
  EXPECT_EQ(stale_at, 26);  // > 0.05 s
  EXPECT_EQ(lost_at, 51);   // > 0.1 s
  // A link that restamps with its receive time but repeats nothing new is caught by lost only.
  thresholds.reactions[static_cast<int>(FaultId::kStaleState)] = FaultReaction::kOff;
  reconfigure();
  tick();
  int lost_again = -1;
  for (int i = 1; i <= 60 && lost_again < 0; ++i) {
    auto raised = tick(kPeriodNs, false);
    EXPECT_FALSE(has(raised, FaultId::kStaleState)) << "off means off";
    if (has(raised, FaultId::kLostConnection)) lost_again = i;
  }
  EXPECT_EQ(lost_again, 51);
}

TEST_F(FaultMonitorTest, MotorTemperatureHasHysteresisAndIsOffWhenNotReported) {
  state.health.motor_temperature.clear();
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(tick().empty());
  EXPECT_NE(monitor.inputs_report(state).find("motor temperature: off (the robot link does not report it)"),
            std::string::npos);
  motors_reported();
  EXPECT_NE(monitor.inputs_report(state).find("motor temperature: on"), std::string::npos);
  state.health.motor_temperature[5] = 91.0;
  auto raised = tick();
  ASSERT_TRUE(has(raised, FaultId::kMotorTemperature, "temperature 91 C > 90 C (clears below 80 C)"));
  EXPECT_EQ(raised[0].reaction, FaultReaction::kHold);
  EXPECT_TRUE(monitor.blocking_start().empty()) << "a hold fault does not refuse start";
  EXPECT_FALSE(monitor.blocking_policy().empty()) << "but refuses policy";
  state.health.motor_temperature[5] = 85.0;  // below the limit, above limit - hysteresis
  EXPECT_TRUE(tick().empty());
  EXPECT_TRUE(monitor.active(FaultId::kMotorTemperature));
  state.health.motor_temperature[5] = 91.0;
  EXPECT_TRUE(tick().empty()) << "no second event while it never cleared";
  state.health.motor_temperature[5] = 79.0;
  tick();
  EXPECT_FALSE(monitor.active(FaultId::kMotorTemperature));
  state.health.motor_temperature[5] = 90.5;
  EXPECT_TRUE(has(tick(), FaultId::kMotorTemperature));
}

TEST_F(FaultMonitorTest, MotorFaultBitsUnderTheMask) {
  motors_reported();
  tick();
  thresholds.motor_fault_mask = 0x0000FF00u;
  reconfigure();
  state.health.motor_error[7] = 0x1;  // masked out
  EXPECT_TRUE(tick().empty());
  state.health.motor_error[7] = 0x300;
  EXPECT_TRUE(has(tick(), FaultId::kMotorFault, "reports fault bits 0x00000300"));
}

TEST_F(FaultMonitorTest, BatteryWhenReportedAndConfigured) {
  state.health.supply_voltage = 30.0;
  EXPECT_TRUE(tick().empty()) << "battery_min_voltage_v = 0: off";
  thresholds.battery_min_voltage_v = 40.0;
  reconfigure();
  EXPECT_TRUE(has(tick(), FaultId::kBattery, "motor supply 30.0 V < 40.0 V"));
  state.health.supply_voltage = std::nan("");  // not reported: off
  tick();
  EXPECT_FALSE(monitor.active(FaultId::kBattery));
}

TEST_F(FaultMonitorTest, CommandStaleArmsWithTheFirstCommand) {
  for (int i = 0; i < 2000; ++i) ASSERT_TRUE(tick().empty()) << "no planner yet: not stale";
  inputs.command_seen = true;
  inputs.last_command_ns = now;
  int at = -1;
  for (int i = 1; i <= 1100 && at < 0; ++i) {
    auto raised = tick();
    if (has(raised, FaultId::kCommandStale, "planner command stale")) {
      at = i;
      EXPECT_EQ(raised[0].reaction, FaultReaction::kHoldPolicy);
    }
  }
  EXPECT_EQ(at, 1001);  // > 2.0 s
  inputs.last_command_ns = now;
  tick();
  EXPECT_FALSE(monitor.active(FaultId::kCommandStale));
}

TEST_F(FaultMonitorTest, LoopOverrunsInARow) {
  tick();
  for (int i = 0; i < 9; ++i) {
    ++inputs.overruns_total;
    EXPECT_TRUE(tick().empty());
  }
  tick();  // one clean tick resets the run
  for (int i = 0; i < 9; ++i) {
    ++inputs.overruns_total;
    EXPECT_TRUE(tick().empty());
  }
  ++inputs.overruns_total;
  EXPECT_TRUE(has(tick(), FaultId::kLoopOverruns, "loop overruns on 10 ticks in a row (limit 10)"));
}

TEST_F(FaultMonitorTest, LinkReportedFaultsAreOneShot) {
  tick();
  monitor.report(FaultId::kCrcFailures, "LowState CRC failures in a row");
  auto raised = tick();
  ASSERT_TRUE(has(raised, FaultId::kCrcFailures, "LowState CRC failures in a row [crc_failures -> damp]"));
  EXPECT_TRUE(tick().empty());
  monitor.report(FaultId::kCrcFailures, "again");
  EXPECT_TRUE(has(tick(), FaultId::kCrcFailures, "again"));
}

// --- reactions through the Controller ------------------------------------------------

class FaultReactionTest : public test::ControllerFixture {
 protected:
  // In POLICY with the start-up events already read.
  void reach_policy() {
    start_and_reach_policy();
    events();
  }
};

TEST_F(FaultReactionTest, PlannerStopsKeepsThePolicyOnTheHoldCommandByDefault) {
  reach_policy();
  CommandVector command = contract.command.hold;
  command[kVx] = 0.4;
  controller.set_command(command, time_ns);
  for (int i = 0; i < 1001; ++i) tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPolicy);
  EXPECT_EQ(controller.telemetry().command, contract.command.hold);
  auto ev = events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].from, SafetyMode::kPolicy);
  EXPECT_EQ(ev[0].to, SafetyMode::kPolicy);
  EXPECT_NE(ev[0].reason.find("[command_stale -> hold_policy]"), std::string::npos) << ev[0].reason;
}

TEST_F(FaultReactionTest, PlannerStopsWithHoldStandsAtTheDefaultPoseUntilTheOperatorResumes) {
  config.safety.reactions[static_cast<int>(FaultId::kCommandStale)] = FaultReaction::kHold;
  reach_policy();
  CommandVector command = contract.command.hold;
  command[kVx] = 0.4;
  controller.set_command(command, time_ns);
  int ticks = 0;
  while (controller.mode() == SafetyMode::kPolicy && ticks < 2000) {
    tick();
    ++ticks;
  }
  ASSERT_EQ(controller.mode(), SafetyMode::kStandUp);
  EXPECT_EQ(ticks, 1001);
  auto ev = events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].from, SafetyMode::kPolicy);
  EXPECT_EQ(ev[0].to, SafetyMode::kStandUp);
  EXPECT_NE(ev[0].reason.find("[command_stale -> hold]"), std::string::npos) << ev[0].reason;
  // Standing with the tracker at the default pose (stiff, not damping) and staying there.
  const JointCommand* out = nullptr;
  for (int i = 0; i < 200; ++i) out = &tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp) << "no automatic return to POLICY after a hold";
  for (int j = 0; j < robot.num_joints(); ++j) {
    EXPECT_NEAR(out->q[j], robot.default_pose()[j], 1e-9);
    EXPECT_GT(out->kp[j], 0.0);
  }
  controller.request(OperatorRequest::kPolicy, time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp) << "policy refused while the planner is still silent";
  controller.set_command(command, time_ns);
  tick();
  controller.request(OperatorRequest::kPolicy, time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPolicy);
}

TEST_F(FaultReactionTest, ConfiguredReactionsDampAndPassive) {
  config.safety.reactions[static_cast<int>(FaultId::kAngularVelocity)] = FaultReaction::kPassive;
  reach_policy();
  state.imu.gyro = {0.0, 0.0, 12.0};
  const JointCommand& out = tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPassive);
  EXPECT_DOUBLE_EQ(out.kp[0], 0.0);
  auto ev = events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_NE(ev[0].reason.find("[angular_velocity -> passive]"), std::string::npos) << ev[0].reason;
  controller.request(OperatorRequest::kStart, time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPassive) << "start refused while the fault is active";
  state.imu.gyro = {0.0, 0.0, 0.0};
  tick();
  controller.request(OperatorRequest::kStart, time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp);
}

TEST_F(FaultReactionTest, MotorFaultDampsAndReportedCrcRunUsesItsReaction) {
  reach_policy();
  state.health.resize_motors(robot.num_joints());
  state.health.motor_error[12] = 0x4;
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kDamp);
  auto ev = events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_NE(ev[0].reason.find("motor 'waist_yaw_joint' reports fault bits 0x00000004 [motor_fault -> damp]"),
            std::string::npos)
      << ev[0].reason;

  state.health = RobotHealth{};
  config.safety.reactions[static_cast<int>(FaultId::kCrcFailures)] = FaultReaction::kPassive;
  reach_policy();
  controller.report_fault(FaultId::kCrcFailures, "LowState CRC failures in a row", time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPassive);
  ev = events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_NE(ev[0].reason.find("[crc_failures -> passive]"), std::string::npos);
}

TEST_F(FaultReactionTest, HotMotorInStandUpIsRecordedAndBlocksAutoPolicy) {
  controller.configure(robot, contract, config);
  controller.activate(time_ns);
  state.health.resize_motors(robot.num_joints());
  tick();
  controller.request(OperatorRequest::kStart, time_ns);
  tick();
  ASSERT_EQ(controller.mode(), SafetyMode::kStandUp);
  state.health.motor_temperature[0] = 95.0;
  tick();
  for (int i = 0; i < 100; ++i) tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp) << "the hold keeps it standing";
  auto ev = events();
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[1].from, SafetyMode::kStandUp);
  EXPECT_EQ(ev[1].to, SafetyMode::kStandUp);
  EXPECT_NE(ev[1].reason.find("[motor_temperature -> hold]"), std::string::npos) << ev[1].reason;
}

TEST_F(FaultReactionTest, LoopOverrunsFromTheLoopDamp) {
  reach_policy();
  for (int i = 0; i < 10; ++i) {
    controller.add_overrun();
    tick();
  }
  EXPECT_EQ(controller.mode(), SafetyMode::kDamp);
  auto ev = events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_NE(ev[0].reason.find("loop overruns"), std::string::npos);
}

// --- the wireless remote through the Controller ----------------------------------------

uint16_t buttons(std::initializer_list<const char*> names) {
  uint16_t mask = 0;
  for (const char* n : names) mask |= static_cast<uint16_t>(1u << remote_button_bit(n));
  return mask;
}

TEST_F(FaultReactionTest, WirelessRemoteStandPolicyChordAndDamp) {
  config.remote.enabled = true;
  config.auto_policy_after_stand_up = false;
  controller.configure(robot, contract, config);
  controller.activate(time_ns);
  state.health.has_remote = true;
  state.health.remote_buttons = buttons({"start"});  // held at start-up: a baseline only
  tick();
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPassive);
  state.health.remote_buttons = 0;
  tick();
  state.health.remote_buttons = buttons({"start"});
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp);
  for (int i = 0; i < 60; ++i) tick();
  state.health.remote_buttons = buttons({"start", "A"});  // A alone is no chord
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp);
  state.health.remote_buttons = buttons({"L1"});
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp);
  state.health.remote_buttons = buttons({"L1", "A"});
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPolicy);
  for (int i = 0; i < 20; ++i) tick();  // held: no repeat
  state.health.remote_buttons = buttons({"B"});
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kDamp);
  state.health.remote_buttons = 0;
  tick();
  state.health.remote_buttons = buttons({"start"});
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kDamp) << "the remote's damp is an e-stop";
  state.health.remote_buttons = buttons({"select"});
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPassive);
  auto ev = events();
  std::vector<std::string> reasons;
  for (const auto& e : ev) reasons.push_back(e.reason);
  ASSERT_EQ(reasons.size(), 4u);
  EXPECT_EQ(reasons[0], "remote stand (start)");
  EXPECT_EQ(reasons[1], "remote policy (L1+A)");
  EXPECT_EQ(reasons[2], "estop: remote damp (B)");
  EXPECT_EQ(reasons[3], "remote reset (select)");
}

TEST(RemoteMapTest, ValidationAndEdges) {
  RemoteMapConfig config;
  config.enabled = true;
  EXPECT_EQ(validate(config), "");
  config.masks[static_cast<int>(RemoteAction::kPolicy)] = 1u << 8;
  EXPECT_NE(validate(config).find("'policy' must be a chord of exactly two buttons (got A)"), std::string::npos);
  config.masks[static_cast<int>(RemoteAction::kPolicy)] = (1u << 8) | (1u << 9);
  EXPECT_NE(validate(config).find("'policy' and 'damp' share B"), std::string::npos) << validate(config);
  RemoteMap map;
  map.configure(RemoteMapConfig{true});
  RemoteAction a;
  EXPECT_FALSE(map.update(0, &a));
  EXPECT_TRUE(map.update(1u << 9, &a));
  EXPECT_EQ(a, RemoteAction::kDamp);
  EXPECT_FALSE(map.update(1u << 9, &a));
  RemoteMap off;
  off.configure(RemoteMapConfig{});
  EXPECT_FALSE(off.update(0, &a));
  EXPECT_FALSE(off.update(1u << 9, &a)) << "disabled by default";
#if HANDOFF_WITH_DDS
  for (int i = 0; i < kRemoteButtonCount; ++i) {
    EXPECT_STREQ(kRemoteButtonNamesInBitOrder[i], dds_transport::kRemoteButtonNames[i]);
  }
#endif
}

#if HANDOFF_WITH_DDS
TEST(FaultInputsFromLowState, TemperaturesMotorstateVoltageAndButtons) {
  namespace dt = dds_transport;
  RobotState in;
  in.resize(29);
  in.health.resize_motors(29);
  in.health.motor_temperature[4] = 77.0;
  in.health.motor_error[2] = 0x10;
  in.health.supply_voltage = 47.5;
  in.health.remote_buttons = 0x0102;
  dt::LowState msg;
  std::memset(&msg, 0, sizeof(msg));
  dt::to_lowstate(in, 5, &msg);
  RobotState out;
  out.resize(29);
  out.health.resize_motors(29);
  ASSERT_EQ(dt::from_lowstate(msg, 29, &out), dt::DdsDecodeError::kNone);
  EXPECT_EQ(out.health.motor_temperature[4], 77.0);
  EXPECT_EQ(out.health.motor_error[2], 0x10u);
  EXPECT_NEAR(out.health.supply_voltage, 47.5, 1e-4);
  EXPECT_EQ(out.health.remote_buttons, 0x0102);
  RobotState bare;  // a caller that did not size the health vectors gets none
  bare.resize(29);
  ASSERT_EQ(dt::from_lowstate(msg, 29, &bare), dt::DdsDecodeError::kNone);
  EXPECT_TRUE(bare.health.motor_temperature.empty());
}
#endif

// --- YAML validation ------------------------------------------------------------------

TEST(FaultConfigTest, KeysLoadAndBadValuesNameTheField) {
  test::TempDir dir;
  const std::string base = test::read_text(test::source_path("config/runtime/sim.yaml"));
  const ControllerConfig loaded = RuntimeFile::load(test::source_path("config/runtime/sim.yaml")).controller;
  EXPECT_EQ(loaded.safety.reactions[static_cast<int>(FaultId::kCommandStale)], FaultReaction::kHoldPolicy);
  auto expect_error = [&](const std::string& yaml, const std::string& expected) {
    const std::string path = dir.write("bad.yaml", yaml);
    try {
      RuntimeFile::load(path);
      ADD_FAILURE() << "expected ConfigError: " << expected;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  };
  // Each case edits the key in place: a second copy of a key is itself an error.
  expect_error(test::replace_once(base, "max_tilt_rad: 1.0", "max_tilt: 1.0"),
               "'controller.safety.max_tilt': unknown field");
  expect_error(test::replace_once(base, "      orientation: damp", "      orientation: hold"),
               "'hold' cannot act on orientation");
  expect_error(test::replace_once(base, "    reactions:\n", "    reactions:\n      non_finite: off\n"),
               "a non-finite state always damps");
  expect_error(test::replace_once(base, "      battery: hold", "      battery: explode"),
               "must be off, hold, hold_policy, damp or passive, got 'explode'");
  expect_error(test::replace_once(base, "      battery: hold", "      battery: hold_policy"),
               "'hold_policy' is for command_stale only");
  expect_error(test::replace_once(base, "    reactions:\n", "    reactions:\n      tilt: damp\n"),
               "'controller.safety.reactions.tilt': unknown fault (known: non_finite");
  expect_error(test::replace_once(base, "motor_fault_mask: 0xFFFFFFFF", "motor_fault_mask: lots"),
               "must be a 32-bit mask");
  expect_error(test::replace_once(base, "command_stale_s: 2.0", "command_stale_s: 0.2"),
               "'controller.safety.command_stale_s': must be > controller.command_timeout_s");
  expect_error(test::replace_once(base, "motor_temperature_hysteresis_c: 10.0", "motor_temperature_hysteresis_c: -1"),
               "motor_temperature_hysteresis_c': must be in [0, 50], got -1");
  expect_error(test::replace_once(base, "loop_overruns_in_a_row: 10", "loop_overruns_in_a_row: 0"),
               "loop_overruns_in_a_row': must be in [1, 100000], got 0");
  expect_error(test::replace_once(base, "policy: \\[L1, A\\]", "policy: [A]"),
               "'policy' must be a chord of exactly two buttons");
  expect_error(test::replace_once(base, "damp: \\[B\\]", "damp: [Z]"), "'controller.remote.damp[0]': unknown button 'Z'");
  expect_error(test::replace_once(base, "stand: \\[start\\]", "stand: [L1]"), "'stand' and 'policy' share L1");
  // A duplicate key names both lines (yaml-cpp alone would keep the first silently).
  expect_error(test::replace_once(base, "  safety:\n", "  safety:\n    max_tilt_rad: 0.5\n"),
               "'controller.safety.max_tilt_rad': duplicate key (lines ");
}

}  // namespace
}  // namespace handoff
