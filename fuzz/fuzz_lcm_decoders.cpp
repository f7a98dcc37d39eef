// libFuzzer target: every LCM decoder the runtime and the sim bridge run on bytes from
// the network (lcm_conversions: decode_bytes + from_message for command_t, operator_t,
// robot_state_t, joint_command_t, tick_telemetry_t, safety_event_t). The first byte
// picks the message type; the rest is the payload. A decoder must never crash, hang,
// read out of bounds or let a non-finite / mis-sized value through as "ok".
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "transport/lcm/lcm_conversions.hpp"

namespace lt = handoff::lcm_transport;

namespace {
constexpr int kJoints = 29;

void check(bool ok) {
  if (!ok) std::abort();  // a decoder said "ok" to something it must reject
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const uint8_t kind = data[0] % 6;
  const uint8_t* payload = data + 1;
  const int n = static_cast<int>(size - 1);
  static handoff_lcm::command_t command;
  static handoff_lcm::operator_t op;
  static handoff_lcm::robot_state_t robot_state;
  static handoff_lcm::joint_command_t joint_command;
  static handoff_lcm::tick_telemetry_t telemetry;
  static handoff_lcm::safety_event_t event;
  switch (kind) {
    case 0:
      if (lt::decode_bytes(payload, n, &command) == lt::DecodeError::kNone) {
        handoff::CommandVector v;
        lt::from_message(command, &v);  // non-finite passes here: the CommandGate rejects it
      }
      break;
    case 1:
      if (lt::decode_bytes(payload, n, &op) == lt::DecodeError::kNone) {
        handoff::OperatorRequest request;
        handoff::parse_operator_request(op.request, &request);
      }
      break;
    case 2:
      if (lt::decode_bytes(payload, n, &robot_state) == lt::DecodeError::kNone) {
        handoff::RobotState state;
        state.resize(kJoints);
        if (lt::from_message(robot_state, kJoints, &state) == lt::DecodeError::kNone) {
          for (int i = 0; i < kJoints; ++i) check(std::isfinite(state.q[i]) && std::isfinite(state.dq[i]));
          for (double v : state.imu.quat_wxyz) check(std::isfinite(v));
        }
      }
      break;
    case 3:
      if (lt::decode_bytes(payload, n, &joint_command) == lt::DecodeError::kNone) {
        handoff::JointCommand out;
        out.resize(kJoints);
        if (lt::from_message(joint_command, kJoints, &out) == lt::DecodeError::kNone) {
          for (int i = 0; i < kJoints; ++i) check(std::isfinite(out.q[i]) && out.kp[i] >= 0.0 && out.kd[i] >= 0.0);
        }
      }
      break;
    case 4:
      if (lt::decode_bytes(payload, n, &telemetry) == lt::DecodeError::kNone) {
        handoff::TickTelemetry t;
        handoff::CommandStats stats;
        lt::from_message(telemetry, &t, &stats);
      }
      break;
    case 5:
      if (lt::decode_bytes(payload, n, &event) == lt::DecodeError::kNone) {
        handoff::SafetyEvent e;
        lt::from_message(event, &e);
      }
      break;
  }
  return 0;
}
