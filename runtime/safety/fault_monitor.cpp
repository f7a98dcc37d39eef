#include "safety/fault_monitor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "observation/observation_terms.hpp"

namespace handoff {

const char* to_string(FaultId id) {
  switch (id) {
    case FaultId::kNonFinite: return "non_finite";
    case FaultId::kStaleState: return "stale_state";
    case FaultId::kLostConnection: return "lost_connection";
    case FaultId::kOrientation: return "orientation";
    case FaultId::kJointVelocity: return "joint_velocity";
    case FaultId::kAngularVelocity: return "angular_velocity";
    case FaultId::kMotorTemperature: return "motor_temperature";
    case FaultId::kMotorFault: return "motor_fault";
    case FaultId::kBattery: return "battery";
    case FaultId::kCommandStale: return "command_stale";
    case FaultId::kCrcFailures: return "crc_failures";
    case FaultId::kLoopOverruns: return "loop_overruns";
    case FaultId::kLinkError: return "link_error";
    case FaultId::kCount: break;
  }
  return "?";
}

const char* to_string(FaultReaction reaction) {
  switch (reaction) {
    case FaultReaction::kOff: return "off";
    case FaultReaction::kHold: return "hold";
    case FaultReaction::kDamp: return "damp";
    case FaultReaction::kPassive: return "passive";
    case FaultReaction::kHoldPolicy: return "hold_policy";
  }
  return "?";
}

bool parse_fault_id(const char* text, FaultId* out) {
  for (int i = 0; i < kFaultCount; ++i) {
    if (std::string(text) == to_string(static_cast<FaultId>(i))) {
      *out = static_cast<FaultId>(i);
      return true;
    }
  }
  return false;
}

bool parse_fault_reaction(const char* text, FaultReaction* out) {
  for (FaultReaction r : {FaultReaction::kOff, FaultReaction::kHold, FaultReaction::kDamp, FaultReaction::kPassive,
                          FaultReaction::kHoldPolicy}) {
    if (std::string(text) == to_string(r)) {
      *out = r;
      return true;
    }
  }
  return false;
}

std::array<FaultReaction, kFaultCount> default_fault_reactions() {
  std::array<FaultReaction, kFaultCount> r;
  r.fill(FaultReaction::kDamp);
  r[static_cast<int>(FaultId::kCommandStale)] = FaultReaction::kHoldPolicy;  // planner gone: stand still
  r[static_cast<int>(FaultId::kMotorTemperature)] = FaultReaction::kHold; // stop walking, keep standing
  r[static_cast<int>(FaultId::kBattery)] = FaultReaction::kHold;
  return r;
}

void FaultMonitor::configure(const RobotConfig& robot, const SafetyThresholds& thresholds) {
  thresholds_ = thresholds;
  thresholds_.reactions[static_cast<int>(FaultId::kNonFinite)] = FaultReaction::kDamp;  // never configurable
  const int n = robot.num_joints();
  velocity_limit_.assign(n, 0.0);
  joint_names_ = robot.joint_names();
  for (int i = 0; i < n; ++i) velocity_limit_[i] = thresholds.joint_velocity_factor * robot.joints[i].velocity_limit;
  raised_.assign(kFaultCount * 2, RaisedFault{});
  for (RaisedFault& r : raised_) r.reason.reserve(240);
  for (std::string& s : active_reason_) s.reserve(240);
  blocking_start_.reserve(240);
  blocking_policy_.reserve(240);
  reset(0);
}

void FaultMonitor::reset(int64_t now_ns) {
  active_.fill(false);
  external_.fill(false);
  for (std::string& s : active_reason_) s.clear();
  raised_count_ = 0;
  blocking_start_.clear();
  blocking_policy_.clear();
  have_tick_ = false;
  last_tick_ = -1;
  last_tick_change_ns_ = now_ns;
  last_overruns_ = -1;
  overrun_run_ = 0;
}

// Condition `condition` of fault `id` this tick; a rising edge queues it with
// `detail` (only read then).
void FaultMonitor::set(FaultId id, bool condition, const char* detail) {
  const int i = static_cast<int>(id);
  if (!enabled(id)) condition = false;
  if (condition && !active_[i]) {
    std::string& reason = active_reason_[i];
    reason = detail;
    reason += " [";
    reason += to_string(id);
    reason += " -> ";
    reason += to_string(reaction(id));
    reason += "]";
    if (raised_count_ < raised_.size()) {
      RaisedFault& r = raised_[raised_count_++];
      r.id = id;
      r.reaction = reaction(id);
      r.reason = reason;
    }
  }
  active_[i] = condition;
}

void FaultMonitor::report(FaultId id, const std::string& detail) {
  if (!enabled(id)) return;
  active_[static_cast<int>(id)] = false;  // one-shot: a rising edge every report
  external_[static_cast<int>(id)] = true;
  set(id, true, detail.c_str());
  active_[static_cast<int>(id)] = false;
}

bool FaultMonitor::pop_raised(RaisedFault* out) {
  if (raised_count_ == 0) return false;
  RaisedFault& first = raised_[0];
  out->id = first.id;
  out->reaction = first.reaction;
  out->reason = first.reason;
  for (size_t k = 1; k < raised_count_; ++k) {
    raised_[k - 1].id = raised_[k].id;
    raised_[k - 1].reaction = raised_[k].reaction;
    raised_[k - 1].reason.swap(raised_[k].reason);
  }
  --raised_count_;
  return true;
}

int FaultMonitor::check(const RobotState& state, const FaultInputs& inputs) {
  const size_t before = raised_count_;
  const int64_t now = inputs.now_ns;
  const size_t n = velocity_limit_.size();
  const SafetyThresholds& t = thresholds_;

  // Non-finite or malformed state: nothing else about it can be judged.
  bool bad = false;
  if (state.q.size() < n || state.dq.size() < n) {
    std::snprintf(text_, sizeof(text_), "robot state has %zu/%zu joints, expected %zu", state.q.size(),
                  state.dq.size(), n);
    bad = true;
  } else {
    const auto& quat = state.imu.quat_wxyz;
    bool finite = true;
    for (double v : quat) finite &= std::isfinite(v);
    for (double v : state.imu.gyro) finite &= std::isfinite(v);
    const double norm = std::sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
    if (!finite || !(norm > 0.5)) {
      std::snprintf(text_, sizeof(text_), "non-finite or invalid IMU state");
      bad = true;
    }
    for (size_t i = 0; i < n && !bad; ++i) {
      if (!std::isfinite(state.q[i]) || !std::isfinite(state.dq[i])) {
        std::snprintf(text_, sizeof(text_), "non-finite state: joint '%s'", joint_names_[i].c_str());
        bad = true;
      }
    }
  }
  set(FaultId::kNonFinite, bad, text_);

  // The link: the state's age, and whether the robot's tick still advances.
  // In double: a sender-supplied time may be anything (no signed overflow).
  const double age_s = (static_cast<double>(now) - static_cast<double>(state.time_ns)) * 1e-9;
  const bool stale = age_s > t.state_timeout_s;
  if (rising(FaultId::kStaleState, stale)) {
    std::snprintf(text_, sizeof(text_), "stale state: %.3f s old > %.3f s", age_s, t.state_timeout_s);
  }
  set(FaultId::kStaleState, stale, text_);
  if (!have_tick_ || state.tick != last_tick_ || state.time_ns != last_state_time_ns_) {
    have_tick_ = true;
    last_tick_ = state.tick;
    last_state_time_ns_ = state.time_ns;
    last_tick_change_ns_ = now;
  }
  const double silent_s = (static_cast<double>(now) - static_cast<double>(last_tick_change_ns_)) * 1e-9;
  const bool lost = silent_s > t.lost_connection_s;
  if (rising(FaultId::kLostConnection, lost)) {
    std::snprintf(text_, sizeof(text_), "lost connection: no new robot state for %.3f s > %.3f s (tick %lld)",
                  silent_s, t.lost_connection_s, static_cast<long long>(last_tick_));
  }
  set(FaultId::kLostConnection, lost, text_);

  if (!bad) {
    const double tilt = tilt_angle(state.imu.quat_wxyz);
    const bool tilted = tilt > t.max_tilt_rad;
    if (rising(FaultId::kOrientation, tilted)) {
      std::snprintf(text_, sizeof(text_), "tilt %.3f rad > %.3f rad", tilt, t.max_tilt_rad);
    }
    set(FaultId::kOrientation, tilted, text_);

    int worst = -1;
    for (size_t i = 0; i < n; ++i) {
      if (std::abs(state.dq[i]) > velocity_limit_[i]) {
        worst = static_cast<int>(i);
        break;
      }
    }
    if (worst >= 0) {
      std::snprintf(text_, sizeof(text_), "joint '%s' velocity %.2f rad/s > %.2f rad/s", joint_names_[worst].c_str(),
                    state.dq[worst], velocity_limit_[worst]);
    }
    set(FaultId::kJointVelocity, worst >= 0, text_);

    const auto& g = state.imu.gyro;
    const double rate = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    const bool spinning = rate > t.max_angular_velocity_rad_s;
    if (rising(FaultId::kAngularVelocity, spinning)) {
      std::snprintf(text_, sizeof(text_), "base angular velocity %.2f rad/s > %.2f rad/s", rate,
                    t.max_angular_velocity_rad_s);
    }
    set(FaultId::kAngularVelocity, spinning, text_);
  }

  // Motor health, where the link reports it.
  const RobotHealth& h = state.health;
  if (h.motor_temperature.size() >= n && n > 0) {
    size_t hottest = 0;
    for (size_t i = 1; i < n; ++i) {
      if (!(h.motor_temperature[i] <= h.motor_temperature[hottest])) hottest = i;
    }
    const double temp = h.motor_temperature[hottest];
    const bool was = active(FaultId::kMotorTemperature);
    const double threshold = was ? t.motor_temperature_limit_c - t.motor_temperature_hysteresis_c
                                 : t.motor_temperature_limit_c;
    const bool hot = !(temp <= threshold);
    if (rising(FaultId::kMotorTemperature, hot)) {
      std::snprintf(text_, sizeof(text_), "motor '%s' temperature %.0f C > %.0f C (clears below %.0f C)",
                    joint_names_[hottest].c_str(), temp, t.motor_temperature_limit_c,
                    t.motor_temperature_limit_c - t.motor_temperature_hysteresis_c);
    }
    set(FaultId::kMotorTemperature, hot, text_);
  } else {
    set(FaultId::kMotorTemperature, false, "");
  }
  if (h.motor_error.size() >= n && n > 0) {
    int faulty = -1;
    for (size_t i = 0; i < n; ++i) {
      if (h.motor_error[i] & t.motor_fault_mask) {
        faulty = static_cast<int>(i);
        break;
      }
    }
    if (faulty >= 0) {
      std::snprintf(text_, sizeof(text_), "motor '%s' reports fault bits 0x%08x", joint_names_[faulty].c_str(),
                    h.motor_error[faulty] & t.motor_fault_mask);
    }
    set(FaultId::kMotorFault, faulty >= 0, text_);
  } else {
    set(FaultId::kMotorFault, false, "");
  }
  if (std::isfinite(h.supply_voltage) && t.battery_min_voltage_v > 0.0) {
    const bool low = h.supply_voltage < t.battery_min_voltage_v;
    if (rising(FaultId::kBattery, low)) {
      std::snprintf(text_, sizeof(text_), "battery: motor supply %.1f V < %.1f V", h.supply_voltage,
                    t.battery_min_voltage_v);
    }
    set(FaultId::kBattery, low, text_);
  } else {
    set(FaultId::kBattery, false, "");  // not reported (any more): not judged
  }

  // The planner: silent for too long once it has spoken.
  if (inputs.command_seen) {
    const double silent = (static_cast<double>(now) - static_cast<double>(inputs.last_command_ns)) * 1e-9;
    const bool quiet = silent > t.command_stale_s;
    if (rising(FaultId::kCommandStale, quiet)) {
      std::snprintf(text_, sizeof(text_), "planner command stale: none for %.2f s > %.2f s", silent, t.command_stale_s);
    }
    set(FaultId::kCommandStale, quiet, text_);
  } else {
    set(FaultId::kCommandStale, false, "");
  }

  // The loop: ticks in a row on which deadlines were missed.
  if (last_overruns_ >= 0 && inputs.overruns_total > last_overruns_) {
    ++overrun_run_;
  } else {
    overrun_run_ = 0;
  }
  last_overruns_ = inputs.overruns_total;
  const bool overrunning = overrun_run_ >= t.loop_overruns_in_a_row;
  if (rising(FaultId::kLoopOverruns, overrunning)) {
    std::snprintf(text_, sizeof(text_), "loop overruns on %d ticks in a row (limit %d)", overrun_run_,
                  t.loop_overruns_in_a_row);
  }
  set(FaultId::kLoopOverruns, overrunning, text_);

  // What the active faults refuse.
  blocking_start_.clear();
  blocking_policy_.clear();
  for (int i = 0; i < kFaultCount; ++i) {
    if (!active_[i]) continue;
    const FaultReaction r = thresholds_.reactions[i];
    if (r == FaultReaction::kHoldPolicy) continue;  // refuses nothing: the policy is what holds
    if (blocking_policy_.empty()) blocking_policy_ = active_reason_[i];
    if (blocking_start_.empty() && (r == FaultReaction::kDamp || r == FaultReaction::kPassive)) {
      blocking_start_ = active_reason_[i];
    }
  }
  return static_cast<int>(raised_count_ - before);
}

std::string FaultMonitor::inputs_report(const RobotState& state) const {
  const size_t n = velocity_limit_.size();
  std::string out;
  auto line = [&](const char* what, bool reported, bool configured) {
    if (!out.empty()) out += "; ";
    out += what;
    out += !configured ? ": off (configured)" : reported ? ": on" : ": off (the robot link does not report it)";
  };
  line("motor temperature", state.health.motor_temperature.size() >= n, enabled(FaultId::kMotorTemperature));
  line("motor fault codes", state.health.motor_error.size() >= n, enabled(FaultId::kMotorFault));
  line("battery", std::isfinite(state.health.supply_voltage),
       enabled(FaultId::kBattery) && thresholds_.battery_min_voltage_v > 0.0);
  line("wireless remote", state.health.has_remote, true);
  return out;
}

}  // namespace handoff
