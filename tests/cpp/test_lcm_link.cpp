// LcmLink over memq:// (in-process, no network): every role's publish/subscribe path,
// malformed traffic counted and survived. Plus the RateLoop's timing bookkeeping.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <thread>
#include <vector>

#include "loop/rate_loop.hpp"
#include "runtime_file/runtime_file.hpp"
#include "transport/lcm/lcm_conversions.hpp"
#include "transport/lcm/lcm_link.hpp"

namespace handoff::lcm_transport {
namespace {

constexpr int kJoints = 29;

RobotState make_state(int64_t tick) {
  RobotState state;
  state.resize(kJoints);
  state.tick = tick;
  state.time_ns = tick * 2'000'000;
  for (int i = 0; i < kJoints; ++i) state.q[i] = 0.01 * i;
  return state;
}

// memq delivers to subscribers of the same instance, so one link hears itself.
TEST(LcmLink, ControllerSideReceivesStatesCommandsAndOperatorRequests) {
  LcmLink link("memq://", LcmTopics{}, LinkRole::kController, kJoints);
  int states = 0, commands = 0, operators = 0;
  int64_t last_tick = -1;
  std::array<double, 3> last_base{};
  link.on_robot_state([&](const RobotState& state, const handoff_lcm::robot_state_t& raw) {
    ++states;
    last_tick = state.tick;
    last_base = {raw.base_pos[0], raw.base_pos[1], raw.base_pos[2]};
    EXPECT_DOUBLE_EQ(state.q[28], 0.28);
  });
  link.on_command([&](const CommandVector& command, const LcmLink::CommandMeta&) {
    ++commands;
    EXPECT_DOUBLE_EQ(command[kVx], 0.5);
  });
  std::string request;
  link.on_operator([&](const OperatorMessage& message) {
    ++operators;
    request = message.request;
  });

  // memq is per instance, so the state goes out through this link's own LCM.
  handoff_lcm::robot_state_t msg;
  to_message(make_state(12), &msg);
  msg.base_pos[2] = 0.75;
  std::vector<uint8_t> bytes(msg.getEncodedSize());
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  ASSERT_EQ(link.lcm().publish(link.topics().robot_state, bytes.data(), bytes.size()), 0);
  handoff_lcm::command_t command;
  to_message(CommandVector{0.5, 0, 0, 0.76, 0, 0, 0, 0, 0, 0}, 1000, 1, &command);
  ASSERT_EQ(link.lcm().publish(link.topics().command, &command), 0);
  handoff_lcm::operator_t request_msg{};
  request_msg.utime = 1;
  request_msg.seq = 1;
  request_msg.request = "start";
  ASSERT_EQ(link.lcm().publish(link.topics().operator_request, &request_msg), 0);
  EXPECT_EQ(link.handle_pending(), 3);
  EXPECT_EQ(states, 1);
  EXPECT_EQ(last_tick, 12);
  EXPECT_DOUBLE_EQ(last_base[2], 0.75);
  EXPECT_EQ(commands, 1);
  EXPECT_EQ(operators, 1);
  EXPECT_EQ(request, "start");
  EXPECT_EQ(link.stats().robot_states, 1);
  EXPECT_EQ(link.stats().dropped(), 0);
}

TEST(LcmLink, RobotSideReceivesJointCommands) {
  LcmLink link("memq://", LcmTopics{}, LinkRole::kRobot, kJoints);
  JointCommand received;
  int count = 0;
  link.on_joint_command([&](const JointCommand& command) {
    ++count;
    received = command;
  });
  JointCommand command;
  command.resize(kJoints);
  command.kp.assign(kJoints, 40.0);
  command.q[5] = 0.3;
  ASSERT_TRUE(link.publish_joint_command(command, 77));
  link.handle_pending();
  ASSERT_EQ(count, 1);
  EXPECT_EQ(received.tick, 77);
  EXPECT_DOUBLE_EQ(received.q[5], 0.3);
  EXPECT_DOUBLE_EQ(received.kp[0], 40.0);
}

TEST(LcmLink, MalformedTrafficIsCountedAndSurvived) {
  LcmLink link("memq://", LcmTopics{}, LinkRole::kController, kJoints);
  int states = 0;
  link.on_robot_state([&](const RobotState&, const handoff_lcm::robot_state_t&) { ++states; });
  const std::string topic = link.topics().robot_state;

  const uint8_t junk[7] = {1, 2, 3, 4, 5, 6, 7};
  link.lcm().publish(topic, junk, sizeof(junk));
  link.lcm().publish(topic, junk, 0);
  handoff_lcm::robot_state_t msg;
  to_message(make_state(1), &msg);
  msg.num_joints = 23;
  msg.q.resize(23);
  msg.dq.resize(23);
  msg.tau.resize(23);
  std::vector<uint8_t> bytes(msg.getEncodedSize());
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  link.lcm().publish(topic, bytes.data(), bytes.size());
  to_message(make_state(2), &msg);
  msg.dq[0] = std::numeric_limits<double>::quiet_NaN();
  bytes.resize(msg.getEncodedSize());
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  link.lcm().publish(topic, bytes.data(), bytes.size());
  // Junk on the operator and command topics too.
  link.lcm().publish(link.topics().operator_request, junk, sizeof(junk));
  link.lcm().publish(link.topics().command, junk, sizeof(junk));
  // And a good one after all of it.
  to_message(make_state(3), &msg);
  bytes.resize(msg.getEncodedSize());
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  link.lcm().publish(topic, bytes.data(), bytes.size());

  link.handle_pending();
  EXPECT_EQ(states, 1);
  EXPECT_EQ(link.stats().malformed, 4);
  EXPECT_EQ(link.stats().size_mismatch, 1);
  EXPECT_EQ(link.stats().non_finite, 1);
  EXPECT_EQ(link.stats().dropped(), 6);
}

TEST(LcmLink, TopicsComeFromTheRuntimeYaml) {
  const LcmTopics topics = RuntimeFile::load(std::string(HANDOFF_SOURCE_DIR) + "/config/runtime/sim.yaml").topics;
  EXPECT_EQ(topics.robot_state, "HANDOFF_ROBOT_STATE");
  EXPECT_EQ(topics.operator_request, "HANDOFF_OPERATOR");
  EXPECT_EQ(topics.safety_event, "HANDOFF_SAFETY_EVENT");
}

TEST(LcmLink, BadUrlIsATransportError) {
  EXPECT_THROW(LcmLink("nosuchprovider://", LcmTopics{}, LinkRole::kController, kJoints), TransportError);
}

TEST(SampleStats, PercentilesAreNearestRank) {
  SampleStats stats(1000);
  for (int i = 1; i <= 1000; ++i) stats.add(i);
  const SampleStats::Summary s = stats.summary();
  EXPECT_EQ(s.count, 1000u);
  EXPECT_DOUBLE_EQ(s.p50, 500);
  EXPECT_DOUBLE_EQ(s.p99, 990);
  EXPECT_DOUBLE_EQ(s.p999, 999);
  EXPECT_DOUBLE_EQ(s.max, 1000);
  EXPECT_DOUBLE_EQ(s.min, 1);
  // The ring keeps the most recent samples.
  for (int i = 0; i < 1000; ++i) stats.add(5.0);
  EXPECT_DOUBLE_EQ(stats.summary().max, 5.0);
}

TEST(RateLoop, KeepsAbsoluteDeadlinesAndCountsOverruns) {
  RateLoop loop(500.0, 4096);
  loop.start();
  const int64_t start = monotonic_ns();
  for (int i = 0; i < 50; ++i) loop.wait();
  const double elapsed_ms = static_cast<double>(monotonic_ns() - start) * 1e-6;
  EXPECT_NEAR(elapsed_ms, 100.0, 15.0);  // 50 periods of 2 ms, no drift from the loop body
  EXPECT_EQ(loop.period_us().count(), 50u);

  // Work longer than three periods: the next wait reports the missed deadlines.
  const int64_t before = loop.overruns();
  const int64_t busy_until = monotonic_ns() + 7'000'000;
  while (monotonic_ns() < busy_until) {
  }
  const RateLoop::Tick tick = loop.wait();
  EXPECT_GE(tick.missed_deadlines, 3);
  EXPECT_EQ(loop.overruns() - before, tick.missed_deadlines);
  // Re-aligned: the following tick is on time again.
  EXPECT_EQ(loop.wait().missed_deadlines, 0);
  EXPECT_NE(loop.report().find("overruns"), std::string::npos);
}

TEST(RateLoop, RealtimeRequestNeverFails) {
  // Whether or not the process may use SCHED_FIFO, the call returns and reports.
  // On its own thread so the scheduling change cannot leak into other tests.
  RealtimeResult result;
  std::thread worker([&] {
    RealtimeOptions options;
    options.priority = 10;
    options.cpu = 0;
    result = apply_realtime(options);
  });
  worker.join();
  EXPECT_TRUE(result.pinned);  // CPU 0 always exists
}

}  // namespace
}  // namespace handoff::lcm_transport
