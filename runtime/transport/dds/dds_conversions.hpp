// Conversions between the runtime's plain data and the robot's unitree_hg messages
// (messages/unitree_hg.idl). Decoding never trusts the sender: the CRC is checked
// first, then finite values and the quaternion. Nothing here allocates.
//
// Motor slots: joint i of the robot config is motor slot i (its motor_index); slots
// beyond the robot's joints (29..34 on the 29-DoF G1) are sent zeroed and disabled.
// LowCmd.reserve[0] carries the sim-only lockstep tick echo (the robot ignores
// reserve words; it is zero on hardware).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "common/types.hpp"
#include "unitree_hg.h"

namespace handoff::dds_transport {

using LowCmd = unitree_hg_msg_dds__LowCmd_;
using LowState = unitree_hg_msg_dds__LowState_;

constexpr int kMotorSlots = 35;
constexpr size_t kLowCmdSize = 1004;    // the robot's packed layouts
constexpr size_t kLowStateSize = 2092;
static_assert(sizeof(LowCmd) == kLowCmdSize, "LowCmd_ must pack like the robot's struct");
static_assert(sizeof(LowState) == kLowStateSize, "LowState_ must pack like the robot's struct");

enum class DdsDecodeError {
  kNone = 0,
  kCrc,           // crc word does not match the payload
  kNonFinite,     // NaN/Inf in a value the receiver would use
  kInvalidValue,  // finite but impossible (zero quaternion, negative gain)
};
const char* to_string(DdsDecodeError error);

uint32_t lowcmd_crc(const LowCmd& msg);
uint32_t lowstate_crc(const LowState& msg);

// Controller side. `msg` must have been zeroed once (padding takes part in the CRC);
// sets every slot, mode_pr/mode_machine, the tick echo and the crc.
void to_lowcmd(const JointCommand& command, uint8_t mode_pr, uint8_t mode_machine, uint32_t tick_echo, LowCmd* msg);
// tick <- msg.tick; time_ns is left for the caller (receive time or the lockstep clock).
DdsDecodeError from_lowstate(const LowState& msg, int num_joints, RobotState* state);

// Robot side (the sim bridge). A disabled slot (mode 0) becomes zero gains and torque.
DdsDecodeError from_lowcmd(const LowCmd& msg, int num_joints, JointCommand* command, uint32_t* tick_echo);
void to_lowstate(const RobotState& state, uint8_t mode_machine, LowState* msg);

// wireless_remote: the remote's 16-bit button field is bytes 2..3 (little-endian);
// names are the buttons of the G1's remote in bit order.
constexpr int kRemoteButtons = 16;
extern const std::array<const char*, kRemoteButtons> kRemoteButtonNames;  // "R1", "L1", "start", ...
uint16_t remote_buttons(const LowState& msg);
int remote_button_index(const char* name);  // -1 when unknown

}  // namespace handoff::dds_transport
