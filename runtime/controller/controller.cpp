#include "controller/controller.hpp"

#include <chrono>
#include <cmath>
#include <exception>
#include <stdexcept>

#include "action/action_processor.hpp"
#include "command/command_gate.hpp"
#include "common/log.hpp"
#include "filter/cop_filter.hpp"
#include "observation/observation_builder.hpp"
#include "policy/policy_runner.hpp"
#include "safety/fault_monitor.hpp"
#include "safety/remote_map.hpp"
#include "safety/safety_state_machine.hpp"
#include "tracker/joint_tracker.hpp"

namespace handoff {

namespace {
using Clock = std::chrono::steady_clock;
double micros(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}
}  // namespace

struct Controller::Impl {
  RobotConfig robot;
  PolicyContract contract;
  ControllerConfig config;
  bool configured = false;

  CommandGate command_gate;
  ObservationBuilder observation;
  PolicyRunner policy;
  ActionProcessor action;
  JointTracker tracker;
  SafetyStateMachine safety;
  FaultMonitor monitor;
  RemoteMap remote;
  RaisedFault raised;                               // reused: no allocation per fault
  std::array<std::string, kRemoteActionCount> remote_reasons;  // "remote damp (B)"
  bool command_seen = false;
  int64_t last_command_ns = 0;
  bool reported_inputs = false;
  CopFilter cop_filter;            // configured only when enabled
  CompositeWbc wbc;                // configured only for a composite contract
  std::vector<double> gains_kp, gains_kd, gains_ff;  // the composite's tracker gains, motor order

  int decimation = 1;
  int64_t ticks_in_policy = 0;    // tracker ticks since POLICY was entered
  int64_t tick = 0;
  SafetyMode handled_mode = SafetyMode::kPassive;  // mode whose entry actions ran
  std::vector<double> last_action;                 // clipped raw action, policy order
  std::vector<double> motor_targets;
  JointCommand output;
  TickTelemetry telemetry;
  double set_targets_us = 0.0;    // this tick's policy step handing targets to the tracker

  void enter_mode(SafetyMode mode, const RobotState& state, int64_t time_ns) {
    if (mode == SafetyMode::kStandUp) tracker.begin_stand_up(state, time_ns);
    if (mode == SafetyMode::kPolicy) {
      observation.reset();
      std::fill(last_action.begin(), last_action.end(), 0.0);
      tracker.reset_targets();
      tracker.reset_policy_gains();
      motor_targets = tracker.targets();  // same size: no allocation
      ticks_in_policy = 0;
      if (wbc.configured()) wbc.reset(state);
    }
    handled_mode = mode;
  }

  // One policy step: obs -> ONNX -> action -> targets. Returns false on a
  // non-finite action (already reported to safety).
  bool run_policy(const RobotState& state, const CommandVector& command, int64_t time_ns) {
    const Clock::time_point t0 = Clock::now();
    const bool composite = wbc.configured();
    CommandVector base_command = command;
    double solve_us = 0.0;
    if (composite) {
      if (wbc.begin_step(state, command, &base_command)) {
        // The base policy takes over again after a stance: it starts as at POLICY entry.
        observation.reset();
        std::fill(last_action.begin(), last_action.end(), 0.0);
      }
      // The IK and the stance need the state and the command only: solved before the inference,
      // their data is still in cache from the last tick rather than behind the network's.
      const Clock::time_point s0 = Clock::now();
      wbc.solve(state, command);
      solve_us = micros(s0, Clock::now());
    }
    const RobotState& seen = composite ? wbc.observed_state(state) : state;
    const double* seen_action = composite ? wbc.observed_last_action(last_action.data()) : last_action.data();
    const std::vector<float>& obs = observation.build(seen, base_command, seen_action);
    std::copy(obs.begin(), obs.end(), policy.input());
    const Clock::time_point t1 = Clock::now();
    try {
      policy.run();
    } catch (const std::exception& e) {
      safety.fault(std::string("policy error: ") + e.what(), time_ns, tick);
      return false;
    }
    const Clock::time_point t2 = Clock::now();
    telemetry.obs_us = micros(t0, t1) - solve_us;
    telemetry.policy_us = micros(t1, t2);
    std::copy(obs.begin(), obs.end(), telemetry.observation.begin());
    const float* raw = policy.output();
    for (int i = 0; i < contract.num_actions(); ++i) telemetry.action[i] = raw[i];
    const bool finite = action.process(raw, last_action.data(), motor_targets.data());
    Clock::time_point t3 = Clock::now();
    telemetry.action_us = micros(t2, t3);
    if (!finite) {
      safety.fault("non-finite action", time_ns, tick);
      return false;
    }
    if (composite) {
      wbc.compose(motor_targets.data(), gains_kp.data(), gains_kd.data(), gains_ff.data());
      tracker.set_policy_gains(gains_kp.data(), gains_kd.data(), gains_ff.data());
      const Clock::time_point t4 = Clock::now();
      telemetry.wbc_us = solve_us + micros(t3, t4);
      telemetry.wbc = wbc.status();
      t3 = t4;
    }
    if (cop_filter.configured()) {
      telemetry.cop = cop_filter.apply(state.q.data(), state.dq.data(), state.imu.quat_wxyz, state.imu.gyro,
                                       motor_targets.data());
      const Clock::time_point t5 = Clock::now();
      telemetry.cop_us = micros(t3, t5);
      t3 = t5;
    }
    tracker.set_targets(motor_targets.data());
    set_targets_us = micros(t3, Clock::now());
    telemetry.policy_ran = true;
    return true;
  }

  void check_faults(int64_t time_ns, const RobotState& state) {
    FaultInputs inputs;
    inputs.now_ns = time_ns;
    inputs.command_seen = command_seen;
    inputs.last_command_ns = last_command_ns;
    inputs.overruns_total = telemetry.overruns;
    monitor.check(state, inputs);
    while (monitor.pop_raised(&raised)) safety.apply_fault(raised.reaction, raised.reason, time_ns, tick);
    safety.set_blocking(monitor.blocking_start(), monitor.blocking_policy());
    if (!reported_inputs) {
      reported_inputs = true;
      HLOG_INFO("controller fault monitor inputs: %s", monitor.inputs_report(state).c_str());
    }
  }

  void check_remote(int64_t time_ns, const RobotState& state) {
    if (!state.health.has_remote) return;
    RemoteAction action;
    if (!remote.update(state.health.remote_buttons, &action)) return;
    safety.request(RemoteMap::request_for(action, safety.mode()), time_ns, remote_reasons[static_cast<int>(action)],
                   tick, OperatorSource::kRemote);
  }

  void step(int64_t time_ns, const RobotState& state) {
    const Clock::time_point t0 = Clock::now();
    check_faults(time_ns, state);
    check_remote(time_ns, state);
    telemetry.monitor_us = micros(t0, Clock::now());
    set_targets_us = 0.0;
    const CommandVector& command = command_gate.current(time_ns);
    telemetry.command = command;

    if (safety.mode() != handled_mode) enter_mode(safety.mode(), state, time_ns);
    if (safety.mode() == SafetyMode::kStandUp) {
      const bool done = tracker.write_stand_up(time_ns, &output);
      if (done) {
        safety.stand_up_complete(config.auto_policy_after_stand_up, time_ns, tick);
        // Go straight on: the first POLICY tick runs the policy.
        if (safety.mode() != handled_mode) enter_mode(safety.mode(), state, time_ns);
      }
    }
    if (safety.mode() == SafetyMode::kPolicy) {
      if (ticks_in_policy % decimation == 0) run_policy(state, command, time_ns);
      ++ticks_in_policy;
    }
    // The policy step may have faulted: re-read the mode for the output.
    switch (safety.mode()) {
      case SafetyMode::kPolicy: {
        const Clock::time_point t1 = Clock::now();
        tracker.write_policy(&output);
        telemetry.tracker_us = set_targets_us + micros(t1, Clock::now());
        break;
      }
      case SafetyMode::kStandUp:
        break;  // written above
      case SafetyMode::kPassive:
      case SafetyMode::kDamp:
        if (handled_mode != safety.mode()) enter_mode(safety.mode(), state, time_ns);
        tracker.write_damping(state, &output);
        break;
    }
  }
};

Controller::Controller() : impl_(std::make_unique<Impl>()) {}
Controller::~Controller() = default;

void Controller::configure(const RobotConfig& robot, const PolicyContract& contract, const ControllerConfig& config) {
  contract.validate_against(robot);
  contract.validate_timing(config.tracker_rate_hz);
  auto next = std::make_unique<Impl>();
  next->robot = robot;
  next->contract = contract;
  next->config = config;
  next->decimation = contract.decimation(config.tracker_rate_hz);
  next->command_gate.configure(contract.command, config.command_timeout_s, config.command_decay_s);
  next->observation.configure(robot, contract);
  next->policy.load(contract);
  if (next->policy.input_dim() != next->observation.total_dim()) {
    throw ContractError("observation dim " + std::to_string(next->observation.total_dim()) + " != ONNX input dim " +
                        std::to_string(next->policy.input_dim()) + " (" + contract.source_path + ")");
  }
  next->action.configure(robot, contract);
  if (contract.is_composite()) {
    next->wbc.configure(robot, contract);
    next->telemetry.composite = true;
  }
  next->tracker.configure(robot, contract, config.stand_up_duration_s, config.damping_kd_scale);
  next->safety.configure();
  next->monitor.configure(robot, config.safety);
  next->safety.set_estop_reset(config.operator_gate.estop_reset);
  const std::string remote_problem = validate(config.remote);
  if (!remote_problem.empty()) throw ConfigError("controller.remote: " + remote_problem);
  next->remote.configure(config.remote);
  for (int a = 0; a < kRemoteActionCount; ++a) {
    next->remote_reasons[a] = std::string("remote ") + to_string(static_cast<RemoteAction>(a)) + " (" +
                              describe_buttons(config.remote.masks[a]) + ")";
  }
  next->raised.reason.reserve(240);
  if (config.cop_filter.enabled) {
    CopFilterConfig cop = config.cop_filter;
    cop.control_dt = contract.control_period_s;
    std::vector<double> lower, upper;
    for (const JointSpec& j : robot.joints) {
      lower.push_back(j.soft_pos_limit[0]);
      upper.push_back(j.soft_pos_limit[1]);
    }
    next->cop_filter.configure(resolve_model_path(robot.mjcf), robot.joint_names(), cop, lower, upper,
                               robot.payload_enabled ? robot.payload : std::vector<PayloadMass>{});
  }

  const int n = robot.num_joints();
  next->last_action.assign(contract.num_actions(), 0.0);
  next->motor_targets = robot.default_pose();
  next->gains_kp.assign(n, 0.0);
  next->gains_kd.assign(n, 0.0);
  next->gains_ff.assign(n, 0.0);
  next->output.resize(n);
  next->telemetry.action.assign(contract.num_actions(), 0.0);
  next->telemetry.joint_target.assign(n, 0.0);
  next->telemetry.observation.assign(next->observation.total_dim(), 0.0f);
  next->configured = true;
  impl_ = std::move(next);
}

void Controller::activate(int64_t time_ns) {
  if (!impl_->configured) throw std::logic_error("Controller::activate before configure");
  impl_->safety.activate(time_ns);
  impl_->monitor.reset(time_ns);
  impl_->remote.reset();
  impl_->command_seen = false;
  impl_->handled_mode = SafetyMode::kPassive;
  impl_->command_gate.reset();
  impl_->tracker.reset_targets();
  impl_->tick = 0;
}

void Controller::deactivate() { impl_->safety.force_damp("deactivate", impl_->telemetry.time_ns, impl_->tick); }

const JointCommand& Controller::update(int64_t time_ns, int64_t period_ns, const RobotState& state) {
  Impl& s = *impl_;
  const Clock::time_point start = Clock::now();
  ++s.tick;
  s.telemetry.time_ns = time_ns;
  s.telemetry.tick = state.tick;  // the robot's tick, so logs join telemetry to states
  s.telemetry.policy_ran = false;
  s.output.time_ns = time_ns;
  s.output.tick = state.tick;
  if (!s.configured) return s.output;  // all zero gains: the motors are limp
  try {
    s.step(time_ns, state);
  } catch (const std::exception& e) {
    s.safety.fault(std::string("controller error: ") + e.what(), time_ns, s.tick);
  } catch (...) {
    s.safety.fault("controller error: unknown exception", time_ns, s.tick);
  }
  if (s.safety.mode() == SafetyMode::kDamp && s.handled_mode != SafetyMode::kDamp) {
    // A fault in the middle of the step: make sure the output is damping.
    s.handled_mode = SafetyMode::kDamp;
    s.tracker.write_damping(state, &s.output);
  }
  s.telemetry.mode = s.safety.mode();
  std::copy(s.output.q.begin(), s.output.q.end(), s.telemetry.joint_target.begin());
  s.telemetry.tick_us = micros(start, Clock::now());
  return s.output;
}

CommandStatus Controller::set_command(const CommandVector& command, int64_t time_ns) {
  const CommandStatus status = impl_->command_gate.submit(command, time_ns);
  if (status != CommandStatus::kRejected) {  // a planner sending only garbage counts as silent
    impl_->command_seen = true;
    impl_->last_command_ns = time_ns;
  }
  return status;
}

void Controller::report_fault(FaultId id, const std::string& reason, int64_t time_ns) {
  impl_->monitor.report(id, reason);
}

bool Controller::request(OperatorRequest request, int64_t time_ns, const std::string& reason, OperatorSource source) {
  return impl_->safety.request(request, time_ns, reason, impl_->tick, source);
}

void Controller::record_event(const std::string& reason, int64_t time_ns) {
  impl_->safety.record(reason, time_ns, impl_->tick);
}

SafetyMode Controller::mode() const { return impl_->safety.mode(); }
const TickTelemetry& Controller::telemetry() const { return impl_->telemetry; }
const CommandStats& Controller::command_stats() const { return impl_->command_gate.stats(); }
bool Controller::pop_event(SafetyEvent* event) { return impl_->safety.pop_event(event); }
void Controller::add_overrun() { ++impl_->telemetry.overruns; }
void Controller::set_command_timing(double timeout_s, double decay_s) {
  impl_->config.command_timeout_s = timeout_s;
  impl_->config.command_decay_s = decay_s;
  impl_->command_gate.set_timing(timeout_s, decay_s);
}
const RobotConfig& Controller::robot() const { return impl_->robot; }
const PolicyContract& Controller::contract() const { return impl_->contract; }
const CompositeWbc& Controller::composite() const { return impl_->wbc; }
const ControllerConfig& Controller::config() const { return impl_->config; }

}  // namespace handoff
