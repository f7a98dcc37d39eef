// The controller: command gate -> observation -> policy -> action -> tracker, with
// the safety state machine deciding what reaches the motors. One instance drives
// the real robot, the sim bridge and Python evaluation (through the bindings).
//
// Lifecycle (ros2_control style): configure() -> activate() -> update()* -> deactivate().
// update() runs at the tracker rate; the policy runs every
// round(control_period / tracker_period) ticks while in POLICY mode.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "command/command_status.hpp"
#include "command/planner_lock.hpp"
#include "contract/policy_contract.hpp"
#include "common/robot_config.hpp"
#include "common/types.hpp"
#include "controller/telemetry.hpp"
#include "filter/cop_filter.hpp"
#include "safety/fault_monitor.hpp"
#include "safety/fault_types.hpp"
#include "safety/operator_gate.hpp"
#include "safety/remote_map.hpp"
#include "safety/safety_types.hpp"
#include "safety/state_freshness.hpp"
#include "wbc/composite_wbc.hpp"

namespace handoff {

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

  // The runtime YAML's `controller:` mapping (`file` names it in errors); throws ConfigError.
  static ControllerConfig parse(const YAML::Node& section, const std::string& file);
};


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
