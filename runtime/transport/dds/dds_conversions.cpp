#include "transport/dds/dds_conversions.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstddef>
#include <cstring>

#include "transport/dds/unitree_crc.hpp"

namespace handoff::dds_transport {

// The CRC runs over the C layout, so pin the offsets the robot's struct has.
static_assert(offsetof(LowCmd, motor_cmd) == 4);
static_assert(sizeof(unitree_hg_msg_dds__MotorCmd_) == 28);
static_assert(offsetof(LowCmd, crc) == kLowCmdSize - 4);
static_assert(offsetof(LowState, tick) == 12);
static_assert(offsetof(LowState, imu_state) == 16);
static_assert(sizeof(unitree_hg_msg_dds__IMUState_) == 56);
static_assert(offsetof(LowState, motor_state) == 72);
static_assert(sizeof(unitree_hg_msg_dds__MotorState_) == 56);
static_assert(offsetof(LowState, wireless_remote) == 2032);
static_assert(offsetof(LowState, crc) == kLowStateSize - 4);

const char* to_string(DdsDecodeError error) {
  switch (error) {
    case DdsDecodeError::kNone: return "ok";
    case DdsDecodeError::kCrc: return "crc mismatch";
    case DdsDecodeError::kNonFinite: return "non-finite value";
    case DdsDecodeError::kInvalidValue: return "invalid value";
  }
  return "?";
}

uint32_t lowcmd_crc(const LowCmd& msg) { return crc32_message(&msg, sizeof(msg)); }
uint32_t lowstate_crc(const LowState& msg) { return crc32_message(&msg, sizeof(msg)); }

void to_lowcmd(const JointCommand& command, uint8_t mode_pr, uint8_t mode_machine, uint32_t tick_echo, LowCmd* msg) {
  msg->mode_pr = mode_pr;
  msg->mode_machine = mode_machine;
  const int n = static_cast<int>(command.q.size());
  for (int i = 0; i < kMotorSlots; ++i) {
    auto& slot = msg->motor_cmd[i];
    if (i < n) {
      slot.mode = 1;
      slot.q = static_cast<float>(command.q[i]);
      slot.dq = static_cast<float>(command.dq[i]);
      slot.tau = static_cast<float>(command.tau_ff[i]);
      slot.kp = static_cast<float>(command.kp[i]);
      slot.kd = static_cast<float>(command.kd[i]);
    } else {
      slot.mode = 0;
      slot.q = slot.dq = slot.tau = slot.kp = slot.kd = 0.0f;
    }
    slot.reserve = 0;
  }
  msg->reserve[0] = tick_echo;
  msg->reserve[1] = msg->reserve[2] = msg->reserve[3] = 0;
  msg->crc = lowcmd_crc(*msg);
}

DdsDecodeError from_lowstate(const LowState& msg, int num_joints, RobotState* state) {
  if (msg.crc != lowstate_crc(msg)) return DdsDecodeError::kCrc;
  const auto& imu = msg.imu_state;
  double norm2 = 0.0;
  for (int k = 0; k < 4; ++k) {
    if (!std::isfinite(imu.quaternion[k])) return DdsDecodeError::kNonFinite;
    norm2 += static_cast<double>(imu.quaternion[k]) * imu.quaternion[k];
  }
  if (norm2 < 0.25) return DdsDecodeError::kInvalidValue;  // far from unit: not an orientation
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(imu.gyroscope[k]) || !std::isfinite(imu.accelerometer[k])) return DdsDecodeError::kNonFinite;
  }
  for (int i = 0; i < num_joints; ++i) {
    const auto& m = msg.motor_state[i];
    if (!std::isfinite(m.q) || !std::isfinite(m.dq) || !std::isfinite(m.tau_est)) return DdsDecodeError::kNonFinite;
  }
  // Validated: only now touch the output, so a dropped message leaves it as it was.
  const double inv_norm = 1.0 / std::sqrt(norm2);
  for (int k = 0; k < 4; ++k) state->imu.quat_wxyz[k] = imu.quaternion[k] * inv_norm;
  for (int k = 0; k < 3; ++k) {
    state->imu.gyro[k] = imu.gyroscope[k];
    state->imu.accel[k] = imu.accelerometer[k];
  }
  for (int i = 0; i < num_joints; ++i) {
    state->q[i] = msg.motor_state[i].q;
    state->dq[i] = msg.motor_state[i].dq;
    state->tau[i] = msg.motor_state[i].tau_est;
  }
  // Motor health and the remote, for the fault monitor, where the caller sized them.
  RobotHealth& health = state->health;
  const bool motors = static_cast<int>(health.motor_temperature.size()) >= num_joints &&
                      static_cast<int>(health.motor_error.size()) >= num_joints;
  double lowest_vol = std::numeric_limits<double>::infinity();
  for (int i = 0; i < num_joints; ++i) {
    const auto& m = msg.motor_state[i];
    if (motors) {
      health.motor_temperature[i] = std::max(m.temperature[0], m.temperature[1]);
      health.motor_error[i] = m.motorstate;
    }
    if (std::isfinite(m.vol) && m.vol < lowest_vol) lowest_vol = m.vol;
  }
  health.supply_voltage = num_joints > 0 && std::isfinite(lowest_vol) ? lowest_vol
                                                                      : std::numeric_limits<double>::quiet_NaN();
  health.remote_buttons = remote_buttons(msg);
  state->tick = msg.tick;
  return DdsDecodeError::kNone;
}

DdsDecodeError from_lowcmd(const LowCmd& msg, int num_joints, JointCommand* command, uint32_t* tick_echo) {
  if (msg.crc != lowcmd_crc(msg)) return DdsDecodeError::kCrc;
  for (int i = 0; i < num_joints; ++i) {
    const auto& s = msg.motor_cmd[i];
    if (!std::isfinite(s.q) || !std::isfinite(s.dq) || !std::isfinite(s.tau) || !std::isfinite(s.kp) ||
        !std::isfinite(s.kd)) {
      return DdsDecodeError::kNonFinite;
    }
    if (s.kp < 0.0f || s.kd < 0.0f) return DdsDecodeError::kInvalidValue;
  }
  for (int i = 0; i < num_joints; ++i) {
    const auto& s = msg.motor_cmd[i];
    const bool on = s.mode != 0;  // a disabled motor produces no torque
    command->q[i] = s.q;
    command->dq[i] = s.dq;
    command->tau_ff[i] = on ? s.tau : 0.0;
    command->kp[i] = on ? s.kp : 0.0;
    command->kd[i] = on ? s.kd : 0.0;
  }
  *tick_echo = msg.reserve[0];
  command->tick = msg.reserve[0];
  return DdsDecodeError::kNone;
}

void to_lowstate(const RobotState& state, uint8_t mode_machine, LowState* msg) {
  msg->mode_pr = 0;
  msg->mode_machine = mode_machine;
  msg->tick = static_cast<uint32_t>(state.tick);
  auto& imu = msg->imu_state;
  const auto& q = state.imu.quat_wxyz;
  for (int k = 0; k < 4; ++k) imu.quaternion[k] = static_cast<float>(q[k]);
  for (int k = 0; k < 3; ++k) {
    imu.gyroscope[k] = static_cast<float>(state.imu.gyro[k]);
    imu.accelerometer[k] = static_cast<float>(state.imu.accel[k]);
  }
  // ZYX Euler angles, as the robot reports beside the quaternion.
  imu.rpy[0] = static_cast<float>(std::atan2(2.0 * (q[0] * q[1] + q[2] * q[3]), 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2])));
  imu.rpy[1] = static_cast<float>(std::asin(std::fmax(-1.0, std::fmin(1.0, 2.0 * (q[0] * q[2] - q[3] * q[1])))));
  imu.rpy[2] = static_cast<float>(std::atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3])));
  imu.temperature = 30;
  const int n = static_cast<int>(state.q.size());
  for (int i = 0; i < kMotorSlots; ++i) {
    auto& m = msg->motor_state[i];
    const bool present = i < n;
    m.mode = present ? 1 : 0;
    m.q = present ? static_cast<float>(state.q[i]) : 0.0f;
    m.dq = present ? static_cast<float>(state.dq[i]) : 0.0f;
    m.ddq = 0.0f;
    m.tau_est = present ? static_cast<float>(state.tau[i]) : 0.0f;
    m.temperature[0] = m.temperature[1] = present ? 30 : 0;
    m.vol = present ? 24.0f : 0.0f;
    const bool health = present && static_cast<int>(state.health.motor_temperature.size()) > i;
    if (health) {
      const double c = std::clamp(state.health.motor_temperature[i], -32768.0, 32767.0);
      m.temperature[0] = m.temperature[1] = static_cast<int16_t>(c);
    }
    m.motorstate = present && static_cast<int>(state.health.motor_error.size()) > i ? state.health.motor_error[i] : 0u;
    if (present && std::isfinite(state.health.supply_voltage)) m.vol = static_cast<float>(state.health.supply_voltage);
  }
  msg->wireless_remote[2] = static_cast<uint8_t>(state.health.remote_buttons & 0xff);
  msg->wireless_remote[3] = static_cast<uint8_t>(state.health.remote_buttons >> 8);
  msg->crc = lowstate_crc(*msg);
}

const std::array<const char*, kRemoteButtons> kRemoteButtonNames = {
    "R1", "L1", "start", "select", "R2", "L2", "F1", "F2", "A", "B", "X", "Y", "up", "right", "down", "left"};

uint16_t remote_buttons(const LowState& msg) {
  return static_cast<uint16_t>(msg.wireless_remote[2] | (msg.wireless_remote[3] << 8));
}

int remote_button_index(const char* name) {
  for (int i = 0; i < kRemoteButtons; ++i) {
    if (std::strcmp(kRemoteButtonNames[i], name) == 0) return i;
  }
  return -1;
}

}  // namespace handoff::dds_transport
