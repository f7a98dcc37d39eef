// The robot's own link: unitree_hg LowCmd_/LowState_ on rt/lowcmd / rt/lowstate over
// Cyclone DDS (C API). The controller side (handoff-runtime) reads LowState and writes
// LowCmd; the robot side (handoff-sim-bridge --transport dds) does the opposite, byte
// for byte as the G1 does (CRC included).
//
// Controller start-up (start_controller): wait for the first valid LowState (a clear
// error naming domain/interface/discovery when none comes), check its mode_machine
// against the configured variant, make sure no other process publishes rt/lowcmd,
// then create the writer and wait for the robot's reader to match it. Releasing the
// onboard motion service is the operator's step before this; the check catches it.
//
// Samples are taken into preallocated, zeroed structs; bad CRCs and bad values are
// dropped and counted, never passed on.
#pragma once

#include <dds/dds.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "transport/dds/dds_config.hpp"
#include "transport/dds/dds_conversions.hpp"

namespace handoff::dds_transport {

// kind: the exit-code class main() maps it to.
class DdsError : public std::runtime_error {
 public:
  enum class Kind { kTransport, kRefused };
  DdsError(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

enum class DdsRole { kController, kRobot };

struct DdsStats {
  int64_t states = 0, commands = 0;                            // accepted
  int64_t crc_failures = 0, non_finite = 0, invalid_value = 0; // dropped
  int64_t crc_failure_run = 0;                                 // consecutive, reset by a good message
  int64_t publish_failures = 0;
  int64_t dropped() const { return crc_failures + non_finite + invalid_value; }
};

class DdsLink {
 public:
  using StateHandler = std::function<void(const RobotState& state, const LowState& raw)>;
  using CommandHandler = std::function<void(const JointCommand& command, uint32_t tick_echo)>;

  // Creates the domain, participant, topics and this role's reader (the robot side
  // its writer too). Throws DdsError.
  DdsLink(const DdsConfig& config, DdsRole role, int num_joints);
  ~DdsLink();
  DdsLink(const DdsLink&) = delete;
  DdsLink& operator=(const DdsLink&) = delete;

  void on_robot_state(StateHandler handler) { state_handler_ = std::move(handler); }
  void on_joint_command(CommandHandler handler) { command_handler_ = std::move(handler); }

  // Controller side, before anything is published: the checks in the file comment.
  // The first LowState is kept and dispatched by the next handle()/handle_pending().
  // Throws DdsError (kTransport: nothing discovered; kRefused: variant mismatch or a
  // second publisher). `log` gets progress lines.
  void start_controller(const std::function<void(const std::string&)>& log);

  // Waits up to timeout_ms for a sample and dispatches all available: >0 handled,
  // 0 timeout, <0 DDS error. handle_pending() never waits.
  int handle(int timeout_ms);
  int handle_pending() { return handle(0); }

  bool publish_joint_command(const JointCommand& command, uint32_t tick_echo);  // controller
  // Robot side. corrupt_crc: a wrong crc word (fault injection in the sim bridge).
  bool publish_robot_state(const RobotState& state, bool corrupt_crc = false);

  // Writers on rt/lowcmd other than ours (controller) / in all (robot), as discovered.
  int lowcmd_writers() const;
  int lowstate_writers() const;
  uint8_t mode_machine() const { return mode_machine_; }  // last seen (controller)
  const DdsStats& stats() const { return stats_; }
  // The longest CRC failure run since the last call (a good LowState ends a run before
  // the controller looks, e.g. in lockstep); resets to the current run.
  int64_t take_crc_failure_peak() {
    const int64_t peak = std::max(crc_failure_peak_, stats_.crc_failure_run);
    crc_failure_peak_ = stats_.crc_failure_run;
    return peak;
  }
  const DdsConfig& config() const { return config_; }
  int num_joints() const { return num_joints_; }

 private:
  int take_states();
  int take_commands();
  void drop(const char* what, DdsDecodeError error);

  DdsConfig config_;
  DdsRole role_;
  int num_joints_;
  dds_entity_t domain_ = 0, participant_ = 0, lowcmd_topic_ = 0, lowstate_topic_ = 0;
  dds_entity_t reader_ = 0, writer_ = 0, lowcmd_probe_ = 0, waitset_ = 0, readcond_ = 0;
  uint8_t mode_machine_ = 0;
  bool have_first_state_ = false, first_state_pending_ = false;
  DdsStats stats_;
  int64_t drops_logged_ = 0;
  int64_t crc_failure_peak_ = 0;

  StateHandler state_handler_;
  CommandHandler command_handler_;

  // Preallocated, zeroed samples (padding takes part in the CRC).
  LowState rx_state_{}, tx_state_{};
  LowCmd rx_cmd_{}, tx_cmd_{};
  RobotState state_;
  JointCommand command_;
};

}  // namespace handoff::dds_transport
