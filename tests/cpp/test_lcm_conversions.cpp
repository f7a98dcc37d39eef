// LCM conversions: round trips, and that malformed bytes, wrong joint counts and
// non-finite values are rejected (never thrown, never a huge allocation).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "transport/lcm/lcm_conversions.hpp"

namespace handoff::lcm_transport {
namespace {

constexpr int kJoints = 29;

RobotState make_state() {
  RobotState state;
  state.resize(kJoints);
  state.time_ns = 123'456'000;
  state.tick = 61;
  state.imu.quat_wxyz = {0.9, 0.1, -0.2, 0.3};
  state.imu.gyro = {0.1, -0.2, 0.3};
  state.imu.accel = {0.0, 0.5, 9.81};
  for (int i = 0; i < kJoints; ++i) {
    state.q[i] = 0.01 * i;
    state.dq[i] = -0.02 * i;
    state.tau[i] = 0.5 * i;
  }
  return state;
}

JointCommand make_command() {
  JointCommand command;
  command.resize(kJoints);
  command.time_ns = 2'000'000;
  command.tick = 7;
  for (int i = 0; i < kJoints; ++i) {
    command.q[i] = 0.1 * i;
    command.dq[i] = -0.1;
    command.kp[i] = 40.0 + i;
    command.kd[i] = 2.0;
    command.tau_ff[i] = 0.25 * i;
  }
  return command;
}

template <typename Msg>
std::vector<uint8_t> encode(const Msg& msg) {
  std::vector<uint8_t> bytes(msg.getEncodedSize());
  EXPECT_EQ(msg.encode(bytes.data(), 0, static_cast<int>(bytes.size())), static_cast<int>(bytes.size()));
  return bytes;
}

// Writes a big-endian int32 into an encoding (to forge counts).
void poke_int32(std::vector<uint8_t>* bytes, size_t offset, int32_t value) {
  const auto v = static_cast<uint32_t>(value);
  (*bytes)[offset] = static_cast<uint8_t>(v >> 24);
  (*bytes)[offset + 1] = static_cast<uint8_t>(v >> 16);
  (*bytes)[offset + 2] = static_cast<uint8_t>(v >> 8);
  (*bytes)[offset + 3] = static_cast<uint8_t>(v);
}

TEST(LcmConversions, RobotStateRoundTrip) {
  const RobotState state = make_state();
  handoff_lcm::robot_state_t msg;
  to_message(state, &msg);
  msg.base_pos[2] = 0.76;
  const std::vector<uint8_t> bytes = encode(msg);

  handoff_lcm::robot_state_t decoded;
  ASSERT_EQ(decode_bytes(bytes.data(), static_cast<int>(bytes.size()), &decoded), DecodeError::kNone);
  EXPECT_DOUBLE_EQ(decoded.base_pos[2], 0.76);
  EXPECT_DOUBLE_EQ(decoded.sim_time, 0.123456);
  RobotState out;
  out.resize(kJoints);
  ASSERT_EQ(from_message(decoded, kJoints, &out), DecodeError::kNone);
  EXPECT_EQ(out.time_ns, state.time_ns);
  EXPECT_EQ(out.tick, state.tick);
  EXPECT_EQ(out.imu.quat_wxyz, state.imu.quat_wxyz);
  EXPECT_EQ(out.imu.gyro, state.imu.gyro);
  EXPECT_EQ(out.imu.accel, state.imu.accel);
  EXPECT_EQ(out.q, state.q);
  EXPECT_EQ(out.dq, state.dq);
  EXPECT_EQ(out.tau, state.tau);
}

TEST(LcmConversions, JointCommandRoundTrip) {
  const JointCommand command = make_command();
  handoff_lcm::joint_command_t msg;
  to_message(command, &msg);
  const std::vector<uint8_t> bytes = encode(msg);
  handoff_lcm::joint_command_t decoded;
  ASSERT_EQ(decode_bytes(bytes.data(), static_cast<int>(bytes.size()), &decoded), DecodeError::kNone);
  JointCommand out;
  out.resize(kJoints);
  ASSERT_EQ(from_message(decoded, kJoints, &out), DecodeError::kNone);
  EXPECT_EQ(out.tick, 7);
  EXPECT_EQ(out.time_ns, 2'000'000);
  EXPECT_EQ(out.q, command.q);
  EXPECT_EQ(out.dq, command.dq);
  EXPECT_EQ(out.kp, command.kp);
  EXPECT_EQ(out.kd, command.kd);
  EXPECT_EQ(out.tau_ff, command.tau_ff);
}

TEST(LcmConversions, TelemetryRoundTrip) {
  TickTelemetry telemetry;
  telemetry.time_ns = 4'000'000;
  telemetry.tick = 2;
  telemetry.mode = SafetyMode::kPolicy;
  telemetry.policy_ran = true;
  telemetry.command = {0.5, 0, 0.1, 0.76, 0, 0, 0, 0, 0, 0};
  telemetry.action.assign(kJoints, 0.3);
  telemetry.joint_target.assign(kJoints, -0.1);
  telemetry.observation.assign(100, 0.25f);
  telemetry.obs_us = 3.5;
  telemetry.policy_us = 40.0;
  telemetry.tick_us = 50.0;
  telemetry.overruns = 4;
  CommandStats stats;
  stats.rejected = 2;
  stats.clamped = 5;

  handoff_lcm::tick_telemetry_t msg;
  to_message(telemetry, stats, &msg);
  const std::vector<uint8_t> bytes = encode(msg);
  handoff_lcm::tick_telemetry_t decoded;
  ASSERT_EQ(decode_bytes(bytes.data(), static_cast<int>(bytes.size()), &decoded), DecodeError::kNone);
  TickTelemetry out;
  CommandStats out_stats;
  ASSERT_EQ(from_message(decoded, &out, &out_stats), DecodeError::kNone);
  EXPECT_EQ(out.mode, SafetyMode::kPolicy);
  EXPECT_TRUE(out.policy_ran);
  EXPECT_EQ(out.command, telemetry.command);
  EXPECT_EQ(out.action, telemetry.action);
  EXPECT_EQ(out.joint_target, telemetry.joint_target);
  EXPECT_EQ(out.observation, telemetry.observation);
  EXPECT_DOUBLE_EQ(out.policy_us, 40.0);
  EXPECT_EQ(out.overruns, 4);
  EXPECT_EQ(out_stats.rejected, 2);
  EXPECT_EQ(out_stats.clamped, 5);
}

TEST(LcmConversions, TelemetryBeforeThePolicyRanEncodes) {
  // PASSIVE ticks: no action yet, but the joint targets are sized.
  TickTelemetry telemetry;
  telemetry.joint_target.assign(kJoints, 0.0);
  handoff_lcm::tick_telemetry_t msg;
  to_message(telemetry, CommandStats{}, &msg);
  const std::vector<uint8_t> bytes = encode(msg);
  handoff_lcm::tick_telemetry_t decoded;
  EXPECT_EQ(decode_bytes(bytes.data(), static_cast<int>(bytes.size()), &decoded), DecodeError::kNone);
}

TEST(LcmConversions, SafetyEventRoundTrip) {
  SafetyEvent event;
  event.time_ns = 10'000'000;
  event.tick = 5;
  event.from = SafetyMode::kPolicy;
  event.to = SafetyMode::kDamp;
  event.reason = "tilt 1.2 rad > 1.0 rad";
  handoff_lcm::safety_event_t msg;
  to_message(event, &msg);
  EXPECT_EQ(msg.from_mode, "POLICY");
  EXPECT_EQ(msg.to_mode, "DAMP");
  const std::vector<uint8_t> bytes = encode(msg);
  handoff_lcm::safety_event_t decoded;
  ASSERT_EQ(decode_bytes(bytes.data(), static_cast<int>(bytes.size()), &decoded), DecodeError::kNone);
  SafetyEvent out;
  ASSERT_EQ(from_message(decoded, &out), DecodeError::kNone);
  EXPECT_EQ(out.from, SafetyMode::kPolicy);
  EXPECT_EQ(out.to, SafetyMode::kDamp);
  EXPECT_EQ(out.reason, event.reason);
  EXPECT_EQ(out.tick, 5);

  decoded.to_mode = "FLYING";
  EXPECT_EQ(from_message(decoded, &out), DecodeError::kInvalidValue);
}

TEST(LcmConversions, CommandAndOperatorRoundTrip) {
  handoff_lcm::command_t msg;
  const CommandVector command{0.4, -0.1, 0.2, 0.7, 0.1, 0.2, 0.3, 0.1, -0.2, 0.3};
  to_message(command, 3'000'000, 9, &msg);
  const std::vector<uint8_t> bytes = encode(msg);
  handoff_lcm::command_t decoded;
  ASSERT_EQ(decode_bytes(bytes.data(), static_cast<int>(bytes.size()), &decoded), DecodeError::kNone);
  CommandVector out{};
  from_message(decoded, &out);
  EXPECT_EQ(out, command);
  EXPECT_EQ(decoded.seq, 9);

  handoff_lcm::operator_t op;
  op.utime = 1;
  op.seq = 2;
  op.request = "push";
  for (int i = 0; i < 6; ++i) op.args[i] = i;
  const std::vector<uint8_t> op_bytes = encode(op);
  handoff_lcm::operator_t op_decoded;
  ASSERT_EQ(decode_bytes(op_bytes.data(), static_cast<int>(op_bytes.size()), &op_decoded), DecodeError::kNone);
  EXPECT_EQ(op_decoded.request, "push");
  EXPECT_DOUBLE_EQ(op_decoded.args[3], 3.0);
}

TEST(LcmConversions, WrongJointCountIsASizeMismatch) {
  RobotState state = make_state();
  state.resize(23);
  handoff_lcm::robot_state_t msg;
  to_message(state, &msg);
  const std::vector<uint8_t> bytes = encode(msg);
  handoff_lcm::robot_state_t decoded;
  ASSERT_EQ(decode_bytes(bytes.data(), static_cast<int>(bytes.size()), &decoded), DecodeError::kNone);
  RobotState out;
  out.resize(kJoints);
  EXPECT_EQ(from_message(decoded, kJoints, &out), DecodeError::kSizeMismatch);
  EXPECT_EQ(out.q.size(), static_cast<size_t>(kJoints));  // untouched

  JointCommand command = make_command();
  command.resize(30);
  handoff_lcm::joint_command_t cmd_msg;
  to_message(command, &cmd_msg);
  JointCommand cmd_out;
  cmd_out.resize(kJoints);
  EXPECT_EQ(from_message(cmd_msg, kJoints, &cmd_out), DecodeError::kSizeMismatch);
}

TEST(LcmConversions, NonFiniteAndInvalidValuesAreRejected) {
  RobotState out;
  out.resize(kJoints);
  handoff_lcm::robot_state_t msg;
  to_message(make_state(), &msg);
  msg.q[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(from_message(msg, kJoints, &out), DecodeError::kNonFinite);
  to_message(make_state(), &msg);
  msg.imu_gyro[1] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(from_message(msg, kJoints, &out), DecodeError::kNonFinite);
  to_message(make_state(), &msg);
  for (double& v : msg.imu_quat) v = 0.0;
  EXPECT_EQ(from_message(msg, kJoints, &out), DecodeError::kInvalidValue);

  JointCommand cmd_out;
  cmd_out.resize(kJoints);
  handoff_lcm::joint_command_t cmd;
  to_message(make_command(), &cmd);
  cmd.tau_ff[0] = std::nan("");
  EXPECT_EQ(from_message(cmd, kJoints, &cmd_out), DecodeError::kNonFinite);
  to_message(make_command(), &cmd);
  cmd.kp[4] = -1.0;
  EXPECT_EQ(from_message(cmd, kJoints, &cmd_out), DecodeError::kInvalidValue);
}

TEST(LcmConversions, MalformedBytesAreRejected) {
  handoff_lcm::robot_state_t msg;
  to_message(make_state(), &msg);
  std::vector<uint8_t> bytes = encode(msg);
  handoff_lcm::robot_state_t decoded;

  // Truncated, empty, garbage, and another type's encoding.
  EXPECT_EQ(decode_bytes(bytes.data(), static_cast<int>(bytes.size()) - 1, &decoded), DecodeError::kMalformed);
  EXPECT_EQ(decode_bytes(bytes.data(), 0, &decoded), DecodeError::kMalformed);
  EXPECT_EQ(decode_bytes(nullptr, 10, &decoded), DecodeError::kMalformed);
  std::vector<uint8_t> garbage(bytes.size(), 0xA5);
  EXPECT_EQ(decode_bytes(garbage.data(), static_cast<int>(garbage.size()), &decoded), DecodeError::kMalformed);
  handoff_lcm::joint_command_t command_msg;
  to_message(make_command(), &command_msg);
  const std::vector<uint8_t> command_bytes = encode(command_msg);
  EXPECT_EQ(decode_bytes(command_bytes.data(), static_cast<int>(command_bytes.size()), &decoded),
            DecodeError::kMalformed);

  // Forged counts: negative and enormous (would be an 8 GB resize in lcm-gen's decoder).
  const size_t count_offset = 8 + 8 + 8 + 8 + 32 + 24 + 24;
  std::vector<uint8_t> forged = bytes;
  poke_int32(&forged, count_offset, -5);
  EXPECT_EQ(decode_bytes(forged.data(), static_cast<int>(forged.size()), &decoded), DecodeError::kMalformed);
  poke_int32(&forged, count_offset, 1 << 30);
  EXPECT_EQ(decode_bytes(forged.data(), static_cast<int>(forged.size()), &decoded), DecodeError::kMalformed);
  // The offset really is num_joints: restoring it decodes again.
  poke_int32(&forged, count_offset, kJoints);
  EXPECT_EQ(decode_bytes(forged.data(), static_cast<int>(forged.size()), &decoded), DecodeError::kNone);

  std::vector<uint8_t> forged_command = command_bytes;
  poke_int32(&forged_command, 8 + 16, 1 << 29);
  handoff_lcm::joint_command_t command_decoded;
  EXPECT_EQ(decode_bytes(forged_command.data(), static_cast<int>(forged_command.size()), &command_decoded),
            DecodeError::kMalformed);

  // A string whose length field lies (0 and negative reach std::string::assign).
  handoff_lcm::operator_t op;
  op.request = "start";
  std::vector<uint8_t> op_bytes = encode(op);
  const size_t length_offset = 8 + 8 + 8;
  handoff_lcm::operator_t op_decoded;
  for (int32_t bad : {0, -3, 1 << 30}) {
    std::vector<uint8_t> forged_op = op_bytes;
    poke_int32(&forged_op, length_offset, bad);
    EXPECT_EQ(decode_bytes(forged_op.data(), static_cast<int>(forged_op.size()), &op_decoded),
              DecodeError::kMalformed)
        << bad;
  }
}

TEST(LcmConversions, ForgedTelemetryCountsAreRejected) {
  TickTelemetry telemetry;
  telemetry.action.assign(kJoints, 0.0);
  telemetry.joint_target.assign(kJoints, 0.0);
  telemetry.observation.assign(100, 0.0f);
  handoff_lcm::tick_telemetry_t msg;
  to_message(telemetry, CommandStats{}, &msg);
  std::vector<uint8_t> bytes = encode(msg);
  const size_t actions_offset = 8 + 8 + 8 + 1 + 1 + 80;
  const size_t obs_offset = actions_offset + 4 + 16 * kJoints;
  handoff_lcm::tick_telemetry_t decoded;
  std::vector<uint8_t> forged = bytes;
  poke_int32(&forged, obs_offset, 1 << 30);
  EXPECT_EQ(decode_bytes(forged.data(), static_cast<int>(forged.size()), &decoded), DecodeError::kMalformed);
  forged = bytes;
  poke_int32(&forged, actions_offset, -1);
  EXPECT_EQ(decode_bytes(forged.data(), static_cast<int>(forged.size()), &decoded), DecodeError::kMalformed);
}

}  // namespace
}  // namespace handoff::lcm_transport
