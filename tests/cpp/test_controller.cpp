#include <cmath>
#include <iterator>
#include <set>
#include <string>

#include "controller_fixture.hpp"
#include "test_support.hpp"

namespace handoff {
namespace {

constexpr int64_t kPeriodNs = 2'000'000;  // 500 Hz

class ControllerTest : public test::ControllerFixture {};

TEST_F(ControllerTest, EndToEndWithHolosomaPolicy) {
  controller.configure(robot, contract, config);
  controller.activate(time_ns);
  for (double& q : state.q) q *= 0.5;  // slumped a bit

  const JointCommand& passive = tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPassive);
  ASSERT_EQ(passive.q.size(), 29u);
  EXPECT_DOUBLE_EQ(passive.kp[3], 0.0);
  EXPECT_DOUBLE_EQ(passive.kd[3], robot.joints[3].kd);
  EXPECT_DOUBLE_EQ(passive.q[3], state.q[3]);

  controller.request(OperatorRequest::kStart, time_ns);
  const JointCommand& first = tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp);
  EXPECT_NEAR(first.q[3], 0.5 * 0.669, 0.01);  // starts from the measured pose
  EXPECT_DOUBLE_EQ(first.kp[3], robot.joints[3].kp);

  int stand_up_ticks = 1;
  while (controller.mode() == SafetyMode::kStandUp && stand_up_ticks < 200) {
    tick();
    ++stand_up_ticks;
  }
  ASSERT_EQ(controller.mode(), SafetyMode::kPolicy);
  EXPECT_EQ(stand_up_ticks, 51);  // 0.1 s at 500 Hz, then straight into POLICY
  EXPECT_TRUE(controller.telemetry().policy_ran);  // the first POLICY tick runs the policy

  state.q = robot.default_pose();
  CommandVector command = contract.command.hold;
  command[kVx] = 0.3;
  EXPECT_EQ(controller.set_command(command, time_ns), CommandStatus::kAccepted);
  int policy_runs = 0;
  std::vector<int> run_ticks;
  for (int i = 1; i <= 100; ++i) {
    const JointCommand& out = tick();
    if (controller.telemetry().policy_ran) {
      ++policy_runs;
      run_ticks.push_back(i);
    }
    for (int j = 0; j < 29; ++j) {
      ASSERT_TRUE(std::isfinite(out.q[j]) && std::isfinite(out.kp[j]) && std::isfinite(out.kd[j]));
      ASSERT_GE(out.q[j], robot.joints[j].soft_pos_limit[0]);
      ASSERT_LE(out.q[j], robot.joints[j].soft_pos_limit[1]);
    }
    ASSERT_DOUBLE_EQ(out.kp[3], contract.kp[3]);
  }
  EXPECT_EQ(controller.mode(), SafetyMode::kPolicy);
  EXPECT_EQ(policy_runs, 10);
  EXPECT_EQ(run_ticks.front(), 10);  // every 10th tick after the first POLICY tick
  const TickTelemetry& telemetry = controller.telemetry();
  EXPECT_EQ(telemetry.observation.size(), 100u);
  EXPECT_EQ(telemetry.action.size(), 29u);
  EXPECT_DOUBLE_EQ(telemetry.command[kVx], 0.3);
  EXPECT_FLOAT_EQ(telemetry.observation[33], 0.3f);  // command_lin_vel vx in the last obs
  EXPECT_GT(telemetry.tick_us, 0.0);

  SafetyEvent event;
  std::vector<SafetyEvent> events;
  while (controller.pop_event(&event)) events.push_back(event);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].to, SafetyMode::kStandUp);
  EXPECT_EQ(events[1].to, SafetyMode::kPolicy);
  EXPECT_EQ(events[1].reason, "stand-up complete");
}

TEST_F(ControllerTest, StopReturnsToStandUpAndFaultsDamp) {
  start_and_reach_policy();
  controller.request(OperatorRequest::kStop, time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp);
  for (int i = 0; i < 60; ++i) tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPolicy);  // auto_policy_after_stand_up

  state.dq[0] = std::nan("");
  const JointCommand& out = tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kDamp);
  EXPECT_DOUBLE_EQ(out.kp[0], 0.0);
  EXPECT_TRUE(std::isfinite(out.q[0]));
  SafetyEvent event, last;
  while (controller.pop_event(&event)) last = event;
  EXPECT_NE(last.reason.find("non-finite state"), std::string::npos) << last.reason;

  // Staying in DAMP: a healthy state and a start request do not leave it.
  state.dq[0] = 0.0;
  controller.request(OperatorRequest::kStart, time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kDamp);
  controller.request(OperatorRequest::kReset, time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kPassive);
}

TEST_F(ControllerTest, StaleCommandDecaysInsideTheController) {
  start_and_reach_policy();
  CommandVector command = contract.command.hold;
  command[kVx] = 0.8;
  command[kWz] = 5.0;  // clamped to 1
  EXPECT_EQ(controller.set_command(command, time_ns), CommandStatus::kClamped);
  command[kVy] = std::nan("");
  EXPECT_EQ(controller.set_command(command, time_ns), CommandStatus::kRejected);
  EXPECT_EQ(controller.command_stats().clamped, 1);
  EXPECT_EQ(controller.command_stats().rejected, 1);
  tick();
  EXPECT_DOUBLE_EQ(controller.telemetry().command[kWz], 1.0);
  for (int i = 0; i < 600; ++i) tick();  // 1.2 s > timeout + decay
  EXPECT_EQ(controller.telemetry().command, contract.command.hold);
}

TEST_F(ControllerTest, EstopFromPolicyAndDeactivate) {
  start_and_reach_policy();
  controller.request(OperatorRequest::kEstop, time_ns, "big red button");
  const JointCommand& out = tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kDamp);
  EXPECT_DOUBLE_EQ(out.kp[5], 0.0);
  controller.request(OperatorRequest::kReset, time_ns);
  controller.request(OperatorRequest::kStart, time_ns);
  tick();
  EXPECT_EQ(controller.mode(), SafetyMode::kStandUp);
  controller.deactivate();
  EXPECT_EQ(controller.mode(), SafetyMode::kDamp);
}

TEST_F(ControllerTest, MismatchingContractIsRefused) {
  PolicyContract wrong = contract;
  wrong.kp[3] = 12.0;
  try {
    controller.configure(robot, wrong, config);
    ADD_FAILURE() << "expected ContractError";
  } catch (const ContractError& e) {
    EXPECT_NE(std::string(e.what()).find("joint 'left_knee_joint': contract kp 12 != robot kp 99.09842778"),
              std::string::npos)
        << e.what();
  }
  // A contract consistent with itself but not with the graph: 101-dim input.
  PolicyContract wider = contract;
  wider.observation.terms.push_back({"command_ang_vel", 1, {1.0}, 0.0});
  wider.input_shape = {1, 101};
  try {
    controller.configure(robot, wider, config);
    ADD_FAILURE() << "expected ContractError";
  } catch (const ContractError& e) {
    EXPECT_NE(std::string(e.what()).find("ONNX input 'actor_obs' shape [1, 100] != contract [1, 101]"),
              std::string::npos)
        << e.what();
  }
  ControllerConfig odd_rate = config;
  odd_rate.tracker_rate_hz = 333.0;
  EXPECT_THROW(controller.configure(robot, contract, odd_rate), ContractError);
}

}  // namespace
}  // namespace handoff

namespace handoff {
namespace {

// The CoP filter sits between action processing and the tracker: with it off the
// targets are the action processor's, with it on every policy tick reports a gate
// verdict and only the 7 subspace joints may differ from the unfiltered targets.
TEST_F(ControllerTest, CopFilterRunsBetweenActionAndTracker) {
  config.cop_filter.enabled = false;
  start_and_reach_policy();
  EXPECT_EQ(controller.telemetry().cop.gate, CopGate::kDisabled);
  std::vector<double> unfiltered;
  for (int i = 0; i < 10; ++i) tick();
  unfiltered = controller.telemetry().joint_target;

  Controller filtered;
  config.cop_filter.enabled = true;
  config.cop_filter.h_tgt = 0.5;  // unreachable margin: every active tick must correct
  filtered.configure(robot, contract, config);
  int64_t t = 1'000'000'000;
  RobotState s = test::standing_state(robot);
  auto step = [&] {
    t += kPeriodNs;
    s.time_ns = t;
    ++s.tick;
    return filtered.update(t, kPeriodNs, s);
  };
  filtered.activate(t);
  step();
  filtered.request(OperatorRequest::kStart, t);
  for (int i = 0; i < 200 && filtered.mode() != SafetyMode::kPolicy; ++i) step();
  ASSERT_EQ(filtered.mode(), SafetyMode::kPolicy);
  for (int i = 0; i < 10; ++i) step();
  const TickTelemetry& tel = filtered.telemetry();
  EXPECT_EQ(tel.cop.gate, CopGate::kActive);  // standing still on level feet
  EXPECT_TRUE(tel.cop.corrected);
  EXPECT_GE(tel.cop.h_pred, tel.cop.h_pred_raw);
  std::set<std::string> subspace(std::begin(CopFilter::kSubspaceJoints), std::end(CopFilter::kSubspaceJoints));
  for (int j = 0; j < robot.num_joints(); ++j) {
    if (!subspace.count(robot.joints[j].name)) {
      EXPECT_DOUBLE_EQ(tel.joint_target[j], unfiltered[j]) << robot.joints[j].name;
    }
  }
}

}  // namespace
}  // namespace handoff
