#include <cmath>

#include "safety/safety_state_machine.hpp"
#include "test_support.hpp"

namespace handoff {
namespace {

constexpr int64_t kNow = 5'000'000'000;

class SafetyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    robot = RobotConfig::load(test::robot_yaml());
    safety.configure(robot, SafetyThresholds{1.0, 1.5, 0.05}, 8);
    safety.activate(0);
    state = test::standing_state(robot, kNow);
  }
  void go_to_policy() {
    ASSERT_TRUE(safety.check_state(state, kNow, 0));  // PASSIVE refuses start after a bad state
    ASSERT_TRUE(safety.request(OperatorRequest::kStart, kNow, "test"));
    safety.stand_up_complete(true, kNow, 1);
    ASSERT_EQ(safety.mode(), SafetyMode::kPolicy);
  }
  std::vector<SafetyEvent> drain() {
    std::vector<SafetyEvent> events;
    SafetyEvent event;
    while (safety.pop_event(&event)) events.push_back(event);
    return events;
  }
  // Checks a faulty state from POLICY: DAMP with a reason containing `needle`.
  void expect_fault(const RobotState& faulty, const std::string& needle, int64_t now = kNow) {
    go_to_policy();
    drain();
    EXPECT_FALSE(safety.check_state(faulty, now, 7));
    EXPECT_EQ(safety.mode(), SafetyMode::kDamp);
    const auto events = drain();
    ASSERT_EQ(events.size(), 1u);
    EXPECT_EQ(events[0].from, SafetyMode::kPolicy);
    EXPECT_EQ(events[0].to, SafetyMode::kDamp);
    EXPECT_EQ(events[0].tick, 7);
    EXPECT_NE(events[0].reason.find(needle), std::string::npos) << events[0].reason;
    EXPECT_TRUE(safety.request(OperatorRequest::kReset, now, "test"));
    EXPECT_EQ(safety.mode(), SafetyMode::kPassive);
  }
  RobotConfig robot;
  SafetyStateMachine safety;
  RobotState state;
};

TEST_F(SafetyTest, NormalLifecycle) {
  EXPECT_EQ(safety.mode(), SafetyMode::kPassive);
  EXPECT_TRUE(safety.check_state(state, kNow, 0));
  EXPECT_FALSE(safety.request(OperatorRequest::kPolicy, kNow, "op"));  // not standing yet
  EXPECT_FALSE(safety.request(OperatorRequest::kReset, kNow, "op"));   // only from DAMP
  EXPECT_TRUE(safety.request(OperatorRequest::kStart, kNow, "op"));
  EXPECT_EQ(safety.mode(), SafetyMode::kStandUp);
  EXPECT_FALSE(safety.request(OperatorRequest::kPolicy, kNow, "op"));  // stand-up not complete
  safety.stand_up_complete(false, kNow, 1);
  EXPECT_EQ(safety.mode(), SafetyMode::kStandUp);
  EXPECT_TRUE(safety.request(OperatorRequest::kPolicy, kNow, "op"));
  EXPECT_EQ(safety.mode(), SafetyMode::kPolicy);
  EXPECT_TRUE(safety.request(OperatorRequest::kStop, kNow, "op"));
  EXPECT_EQ(safety.mode(), SafetyMode::kStandUp);
  EXPECT_TRUE(safety.request(OperatorRequest::kDamp, kNow, "op"));
  EXPECT_EQ(safety.mode(), SafetyMode::kDamp);
  EXPECT_FALSE(safety.request(OperatorRequest::kStart, kNow, "op"));
  EXPECT_TRUE(safety.request(OperatorRequest::kReset, kNow, "op"));
  EXPECT_EQ(safety.mode(), SafetyMode::kPassive);
  const auto events = drain();
  ASSERT_EQ(events.size(), 5u);  // start, policy, stop, damp, reset
  EXPECT_EQ(events[0].to, SafetyMode::kStandUp);
  EXPECT_EQ(events[1].from, SafetyMode::kStandUp);
  EXPECT_EQ(events[1].to, SafetyMode::kPolicy);
  EXPECT_EQ(events[2].to, SafetyMode::kStandUp);
  EXPECT_EQ(events[4].from, SafetyMode::kDamp);
  EXPECT_EQ(events[4].to, SafetyMode::kPassive);
}

TEST_F(SafetyTest, TiltFault) {
  RobotState tilted = state;
  const double angle = 1.2;
  tilted.imu.quat_wxyz = {std::cos(angle / 2), std::sin(angle / 2), 0, 0};
  expect_fault(tilted, "tilt 1.200 rad > 1.000 rad");
  tilted.imu.quat_wxyz = {std::cos(0.45), std::sin(0.45), 0, 0};  // 0.9 rad: fine
  EXPECT_TRUE(safety.check_state(tilted, kNow, 0));
}

TEST_F(SafetyTest, JointVelocityFault) {
  RobotState fast = state;
  fast.dq[3] = -31.0;  // knee: 1.5 * 20 = 30 rad/s
  expect_fault(fast, "joint 'left_knee_joint' velocity -31.00 rad/s > 30.00 rad/s");
}

TEST_F(SafetyTest, NonFiniteStateFault) {
  RobotState bad = state;
  bad.q[10] = std::nan("");
  expect_fault(bad, "non-finite state: joint 'right_ankle_pitch_joint'");
  bad = state;
  bad.imu.gyro[1] = INFINITY;
  expect_fault(bad, "IMU");
  bad = state;
  bad.dq.resize(5);
  expect_fault(bad, "joints");
}

TEST_F(SafetyTest, StaleStateFault) {
  expect_fault(state, "stale state", kNow + 60'000'000);  // 60 ms > 50 ms
  EXPECT_TRUE(safety.check_state(state, kNow + 40'000'000, 0));
}

TEST_F(SafetyTest, ExternalFaultsAndPassiveRefusesStartWhenUnhealthy) {
  go_to_policy();
  safety.fault("policy error: boom", kNow, 3);
  EXPECT_EQ(safety.mode(), SafetyMode::kDamp);
  EXPECT_EQ(safety.last_reason(), "policy error: boom");
  safety.request(OperatorRequest::kReset, kNow, "op");
  RobotState bad = state;
  bad.q[0] = std::nan("");
  EXPECT_FALSE(safety.check_state(bad, kNow, 4));
  EXPECT_EQ(safety.mode(), SafetyMode::kPassive);  // PASSIVE already damps
  EXPECT_FALSE(safety.request(OperatorRequest::kStart, kNow, "op"));
  EXPECT_TRUE(safety.check_state(state, kNow, 5));
  EXPECT_TRUE(safety.request(OperatorRequest::kStart, kNow, "op"));
}

TEST_F(SafetyTest, EstopLatchesUntilReset) {
  go_to_policy();
  EXPECT_TRUE(safety.request(OperatorRequest::kEstop, kNow, "button"));
  EXPECT_EQ(safety.mode(), SafetyMode::kDamp);
  EXPECT_TRUE(safety.estop_latched());
  EXPECT_FALSE(safety.request(OperatorRequest::kStart, kNow, "op"));
  EXPECT_FALSE(safety.request(OperatorRequest::kPolicy, kNow, "op"));
  EXPECT_TRUE(safety.check_state(state, kNow, 0));
  EXPECT_EQ(safety.mode(), SafetyMode::kDamp);  // a healthy state does not clear it
  EXPECT_TRUE(safety.estop_latched());
  EXPECT_TRUE(safety.request(OperatorRequest::kReset, kNow, "op"));
  EXPECT_FALSE(safety.estop_latched());
  EXPECT_EQ(safety.mode(), SafetyMode::kPassive);
  const auto events = drain();
  EXPECT_NE(events[events.size() - 2].reason.find("estop"), std::string::npos);
}

TEST_F(SafetyTest, EventQueueIsBoundedAndKeepsNewest) {
  for (int i = 0; i < 10; ++i) {
    const std::string index = std::to_string(i);
    safety.request(OperatorRequest::kDamp, kNow + i, std::string("d").append(index));
    safety.request(OperatorRequest::kReset, kNow + i, std::string("r").append(index));
  }
  EXPECT_EQ(safety.pending_events(), 8u);
  EXPECT_EQ(safety.dropped_events(), 12);
  const auto events = drain();
  ASSERT_EQ(events.size(), 8u);
  EXPECT_EQ(events.front().reason, "d6");
  EXPECT_EQ(events.back().reason, "r9");
}

}  // namespace
}  // namespace handoff
