// The controller: command gate -> observation -> policy -> action -> tracker, with
// the safety state machine deciding what reaches the motors. One instance drives
// the real robot, the sim bridge and Python evaluation (through the bindings).
//
// Lifecycle (ros2_control style): configure() -> activate() -> update()* -> deactivate().
// update() runs at the tracker rate; the policy runs every
// round(control_period / tracker_period) ticks while in POLICY mode.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/policy_contract.hpp"
#include "common/robot_config.hpp"
#include "common/types.hpp"
#include "filter/cop_filter.hpp"
#include "safety/fault_types.hpp"
#include "safety/remote_map.hpp"
#include "wbc/composite_wbc.hpp"

namespace handoff {

// controller.safety: the fault monitor's thresholds and each fault's reaction
// (safety/fault_monitor.hpp). Inputs a link does not report (LCM: temperatures, motor
// fault codes, supply voltage) leave their checks off for that link.
struct SafetyThresholds {
  double max_tilt_rad = 1.0;            // angle between the IMU's z axis and world up
  double joint_velocity_factor = 1.5;   // fault when |dq| > factor * velocity_limit
  double state_timeout_s = 0.05;        // robot state older than this -> fault
  double max_angular_velocity_rad_s = 10.0;   // |IMU gyro|
  double lost_connection_s = 0.1;       // no new state (tick and time unchanged) this long
  double motor_temperature_limit_c = 90.0;    // hottest motor (winding or casing)
  double motor_temperature_hysteresis_c = 10.0;  // clears below limit - hysteresis
  uint32_t motor_fault_mask = 0xFFFFFFFFu;    // motorstate bits that are faults
  double battery_min_voltage_v = 0.0;   // lowest motor supply voltage; 0 = off
  double command_stale_s = 2.0;         // planner silent this long (once it has spoken)
  int loop_overruns_in_a_row = 10;      // consecutive ticks with missed deadlines
  std::array<FaultReaction, kFaultCount> reactions = default_fault_reactions();
};

// controller.link: when a received robot state counts as fresh (the runtime's robot
// link; safety/state_freshness.hpp). Lockstep re-sends are answered, not counted.
struct LinkFreshnessConfig {
  int max_repeated_states = 3;       // free-running: states in a row with an unchanged tick
  double max_state_lag_s = 0.075;    // sender clock behind ours by more than this vs the stream's best
};

// controller.planner: the one planner the runtime listens to (command/planner_lock.hpp).
struct PlannerLockConfig {
  double max_rate_hz = 100.0;        // accepted commands per second from the locked source
  int burst = 10;                    // commands beyond the rate a burst may carry
};

// controller.operator: which operator requests count (safety/operator_gate.hpp).
struct OperatorGateConfig {
  double max_request_age_s = 0.5;    // |request utime - robot clock| above this: refused
  // estop_reset[who latched] = bit mask of OperatorSource values that may `reset` it.
  std::array<uint8_t, kOperatorSourceCount> estop_reset = {
      static_cast<uint8_t>(1u << static_cast<int>(OperatorSource::kLcm) | 1u << static_cast<int>(OperatorSource::kRemote)),
      static_cast<uint8_t>(1u << static_cast<int>(OperatorSource::kRemote))};
};

struct ControllerConfig {
  double tracker_rate_hz = 500.0;
  double command_timeout_s = 0.5;       // older commands decay to the contract's hold command
  double command_decay_s = 0.5;         // linear blend to the hold command over this time
  double stand_up_duration_s = 2.0;     // PASSIVE/DAMP -> default pose interpolation time
  bool auto_policy_after_stand_up = true;
  double damping_kd_scale = 1.0;        // DAMP/PASSIVE: kp = 0, kd = scale * config kd
  SafetyThresholds safety;
  LinkFreshnessConfig link;
  PlannerLockConfig planner;
  OperatorGateConfig operator_gate;     // the `operator:` section
  RemoteMapConfig remote;               // controller.remote: the wireless remote's buttons
  // Deploy-time CoP filter between action processing and the tracker (paper C.1);
  // the `cop_filter:` section, off unless `enabled: true`.
  CopFilterConfig cop_filter = [] { CopFilterConfig c; c.enabled = false; return c; }();

  static ControllerConfig load(const std::string& yaml_path);  // the `controller:` section
};

struct SafetyEvent {
  int64_t time_ns = 0;
  int64_t tick = 0;
  SafetyMode from = SafetyMode::kPassive, to = SafetyMode::kPassive;
  std::string reason;
};

struct CommandStats {
  int64_t accepted = 0, rejected = 0, clamped = 0;
};

// What the runtime's link guards refused (planner lock, operator gate, state
// freshness), for telemetry; all zero where nothing guards (the bindings).
struct GuardStats {
  int64_t commands_other_source = 0;   // another planner while one is locked
  int64_t commands_out_of_order = 0;   // seq not above the locked planner's last
  int64_t commands_rate_limited = 0;   // beyond controller.planner.max_rate_hz + burst
  int64_t operator_refused = 0;        // stale, out of order, or a reset not allowed
  int64_t states_refused = 0;          // repeated (free-running), backwards or lagging states
};

// What the last update() did, for telemetry; refreshed in place every tick.
struct TickTelemetry {
  int64_t time_ns = 0;
  int64_t tick = 0;
  SafetyMode mode = SafetyMode::kPassive;
  bool policy_ran = false;
  CommandVector command{};             // as used (after validation / decay)
  std::vector<double> action;          // raw policy output (policy order)
  std::vector<double> joint_target;    // motor order
  std::vector<float> observation;      // last policy input
  CopFilterResult cop;                 // the CoP filter's last policy-tick verdict
  bool composite = false;              // a composite contract: `wbc` is filled on policy ticks
  WbcStatus wbc;
  // Stage times in µs. obs/policy (Session::Run)/action/wbc/cop: the last policy tick's
  // (action includes copying the observation and raw action into this telemetry);
  // monitor (fault monitor + remote) and tracker (targets in, command out): this tick's.
  double obs_us = 0.0, policy_us = 0.0, tick_us = 0.0;
  double wbc_us = 0.0;                 // the composite's IK (and stance) on the last policy tick
  double action_us = 0.0, cop_us = 0.0, monitor_us = 0.0, tracker_us = 0.0;
  int64_t overruns = 0;
};

enum class CommandStatus { kAccepted, kClamped, kRejected };

class Controller {
 public:
  Controller();
  ~Controller();
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  // Loads the ONNX session, checks the contract against the robot and the graph,
  // and preallocates every buffer. Throws ConfigError/ContractError.
  void configure(const RobotConfig& robot, const PolicyContract& contract, const ControllerConfig& config);
  void activate(int64_t time_ns);   // enters PASSIVE
  void deactivate();                // leaves the controller in DAMP

  // One tracker tick. Returns the command for the motors (motor order). Never throws;
  // any internal failure becomes a DAMP transition with its reason.
  const JointCommand& update(int64_t time_ns, int64_t period_ns, const RobotState& state);

  // Planner command. Non-finite -> rejected (previous command kept); out of range ->
  // clamped. Both counted and reported.
  CommandStatus set_command(const CommandVector& command, int64_t time_ns);
  // Returns false when it changed nothing (not applicable, or refused: a refusal is
  // also a safety event with its reason). `source` decides who may reset an e-stop.
  bool request(OperatorRequest request, int64_t time_ns, const std::string& reason = "operator",
               OperatorSource source = OperatorSource::kLcm);
  // A safety event without a transition (a refused request, a planner take-over).
  void record_event(const std::string& reason, int64_t time_ns);

  SafetyMode mode() const;
  const TickTelemetry& telemetry() const;
  const CommandStats& command_stats() const;
  // Safety transitions since the last call, oldest first (bounded queue).
  bool pop_event(SafetyEvent* event);
  void add_overrun();  // the loop reports a missed deadline
  // The robot link detected a fault (CRC run, variant change, second controller):
  // handled with the configured reaction of `id` (kCrcFailures or kLinkError).
  void report_fault(FaultId id, const std::string& reason, int64_t time_ns);
  // Command staleness timing (controller.command_timeout_s / command_decay_s), changed
  // between ticks by a SIGHUP reload; the current command is kept.
  void set_command_timing(double timeout_s, double decay_s);

  const RobotConfig& robot() const;
  const PolicyContract& contract() const;
  // The composite whole-body stage (configured only for a `kind: composite` contract).
  const CompositeWbc& composite() const;
  const ControllerConfig& config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace handoff
