// Fault identities and reactions shared by the fault monitor, the safety state machine
// and the configuration (controller.safety in the runtime YAML).
#pragma once

#include <array>
#include <cstdint>

namespace handoff {

// What a fault does to a robot that is standing up or walking (PASSIVE and DAMP are
// already limp; there a fault only refuses `start`/`policy`).
//   kOff:     the check is disabled
//   kHold:    stand at the default pose with the tracker (POLICY -> STAND_UP, no
//             automatic return to POLICY: the operator sends `policy` once it clears)
//   kDamp:    DAMP (kp = 0, kd damping; `reset` -> PASSIVE)
//   kPassive: PASSIVE (damping as well, but `start` is accepted once the fault clears)
//   kHoldPolicy: keep POLICY on the contract's hold command (zero velocity: the policy
//             stands in place; the command gate has decayed to it by then) and record
//             the event. The default for command_stale: in the sim, the tracker's static
//             stand (kHold) entered mid-stride without the support band falls within
//             ~1.2 s, while the walking policy on its hold command stays up.
enum class FaultReaction : int8_t { kOff = 0, kHold = 1, kDamp = 2, kPassive = 3, kHoldPolicy = 4 };

enum class FaultId : int8_t {
  kNonFinite = 0,     // NaN/Inf or wrongly sized state (always damp)
  kStaleState,        // state older than state_timeout_s at the update
  kLostConnection,    // no new robot state (tick and time unchanged) for lost_connection_s
  kOrientation,       // tilt > max_tilt_rad
  kJointVelocity,     // |dq| > joint_velocity_factor * velocity_limit
  kAngularVelocity,   // |gyro| > max_angular_velocity_rad_s
  kMotorTemperature,  // hottest motor > motor_temperature_limit_c (hysteresis)
  kMotorFault,        // motorstate & motor_fault_mask != 0
  kBattery,           // lowest motor supply voltage < battery_min_voltage_v
  kCommandStale,      // planner silent for command_stale_s (after its first command)
  kCrcFailures,       // robot link: LowState CRC failures in a row
  kLoopOverruns,      // loop deadlines missed on loop_overruns_in_a_row ticks in a row
  kLinkError,         // robot link: other faults (variant changed, second controller)
  kCount,
};
constexpr int kFaultCount = static_cast<int>(FaultId::kCount);

const char* to_string(FaultId id);           // the YAML key: "orientation", "command_stale", ...
const char* to_string(FaultReaction reaction);  // "off", "hold", "damp", "passive"
bool parse_fault_id(const char* text, FaultId* out);
bool parse_fault_reaction(const char* text, FaultReaction* out);

// The reactions a fresh configuration has (controller.safety.reactions overrides).
std::array<FaultReaction, kFaultCount> default_fault_reactions();

}  // namespace handoff
