#include "safety/safety_state_machine.hpp"

#include <cmath>
#include <cstdio>

#include "observation/observation_terms.hpp"

namespace handoff {

void SafetyStateMachine::configure(const RobotConfig& robot, const SafetyThresholds& thresholds,
                                   size_t event_capacity) {
  thresholds_ = thresholds;
  velocity_limit_.assign(robot.num_joints(), 0.0);
  joint_names_ = robot.joint_names();
  for (int i = 0; i < robot.num_joints(); ++i) {
    velocity_limit_[i] = thresholds.joint_velocity_factor * robot.joints[i].velocity_limit;
  }
  events_.assign(std::max<size_t>(event_capacity, 1), SafetyEvent{});
  for (SafetyEvent& event : events_) event.reason.reserve(160);  // typical reasons fit: no allocation
  last_fault_.reserve(160);
  last_reason_.reserve(160);
  blocking_start_.reserve(240);
  blocking_policy_.reserve(240);
  blocking_start_.clear();
  blocking_policy_.clear();
  hold_ = false;
  event_head_ = event_count_ = 0;
  dropped_events_ = 0;
  mode_ = SafetyMode::kPassive;
  estop_latched_ = false;
  stand_up_done_ = false;
}

void SafetyStateMachine::activate(int64_t time_ns) {
  estop_latched_ = false;
  stand_up_done_ = false;
  hold_ = false;
  last_fault_.clear();
  blocking_start_.clear();
  blocking_policy_.clear();
  if (mode_ != SafetyMode::kPassive) transition(SafetyMode::kPassive, "activate", time_ns, 0);
}

bool SafetyStateMachine::find_fault(const RobotState& state, int64_t now_ns) {
  char text[160];
  const size_t n = velocity_limit_.size();
  if (state.q.size() < n || state.dq.size() < n) {
    std::snprintf(text, sizeof(text), "robot state has %zu/%zu joints, expected %zu", state.q.size(),
                  state.dq.size(), n);
    last_fault_ = text;
    return true;
  }
  const auto& quat = state.imu.quat_wxyz;
  bool finite = true;
  for (double v : quat) finite &= std::isfinite(v);
  for (double v : state.imu.gyro) finite &= std::isfinite(v);
  const double quat_norm = std::sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  if (!finite || !(quat_norm > 0.5)) {
    last_fault_ = "non-finite or invalid IMU state";
    return true;
  }
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(state.q[i]) || !std::isfinite(state.dq[i])) {
      std::snprintf(text, sizeof(text), "non-finite state: joint '%s'", joint_names_[i].c_str());
      last_fault_ = text;
      return true;
    }
  }
  const double age_s = static_cast<double>(now_ns - state.time_ns) * 1e-9;
  if (age_s > thresholds_.state_timeout_s) {
    std::snprintf(text, sizeof(text), "stale state: %.3f s old > %.3f s", age_s, thresholds_.state_timeout_s);
    last_fault_ = text;
    return true;
  }
  const double tilt = tilt_angle(quat);
  if (tilt > thresholds_.max_tilt_rad) {
    std::snprintf(text, sizeof(text), "tilt %.3f rad > %.3f rad", tilt, thresholds_.max_tilt_rad);
    last_fault_ = text;
    return true;
  }
  for (size_t i = 0; i < n; ++i) {
    if (std::abs(state.dq[i]) > velocity_limit_[i]) {
      std::snprintf(text, sizeof(text), "joint '%s' velocity %.2f rad/s > %.2f rad/s", joint_names_[i].c_str(),
                    state.dq[i], velocity_limit_[i]);
      last_fault_ = text;
      return true;
    }
  }
  return false;
}

bool SafetyStateMachine::check_state(const RobotState& state, int64_t now_ns, int64_t tick) {
  if (!find_fault(state, now_ns)) {
    last_fault_.clear();
    return true;
  }
  if (mode_ == SafetyMode::kStandUp || mode_ == SafetyMode::kPolicy) transition(SafetyMode::kDamp, last_fault_, now_ns, tick);
  return false;
}

void SafetyStateMachine::fault(const std::string& reason, int64_t time_ns, int64_t tick) {
  if (mode_ != SafetyMode::kDamp) transition(SafetyMode::kDamp, reason, time_ns, tick);
}

void SafetyStateMachine::force_damp(const std::string& reason, int64_t time_ns, int64_t tick) {
  if (mode_ != SafetyMode::kDamp) transition(SafetyMode::kDamp, reason, time_ns, tick);
}

bool SafetyStateMachine::request(OperatorRequest request, int64_t time_ns, const std::string& reason, int64_t tick,
                                 OperatorSource source) {
  switch (request) {
    case OperatorRequest::kStart:
      if (mode_ != SafetyMode::kPassive || !last_fault_.empty() || !blocking_start_.empty()) return false;
      stand_up_done_ = false;
      hold_ = false;
      transition(SafetyMode::kStandUp, reason, time_ns, tick);
      return true;
    case OperatorRequest::kPolicy:
      if (mode_ != SafetyMode::kStandUp || !stand_up_done_ || !blocking_policy_.empty()) return false;
      hold_ = false;
      transition(SafetyMode::kPolicy, reason, time_ns, tick);
      return true;
    case OperatorRequest::kStop:
      if (mode_ != SafetyMode::kPolicy) return false;
      stand_up_done_ = false;
      transition(SafetyMode::kStandUp, reason, time_ns, tick);
      return true;
    case OperatorRequest::kDamp:
      if (mode_ == SafetyMode::kDamp) return false;
      transition(SafetyMode::kDamp, reason, time_ns, tick);
      return true;
    case OperatorRequest::kEstop: {
      const bool changed = !estop_latched_ || mode_ != SafetyMode::kDamp;
      // The first latcher keeps the latch: a second e-stop must not widen who may reset it.
      if (!estop_latched_) estop_source_ = source;
      estop_latched_ = true;
      if (mode_ != SafetyMode::kDamp) transition(SafetyMode::kDamp, "estop: " + reason, time_ns, tick);
      return changed;
    }
    case OperatorRequest::kReset:
      if (mode_ != SafetyMode::kDamp) return false;
      if (estop_latched_ && !(estop_reset_[static_cast<int>(estop_source_)] & (1u << static_cast<int>(source)))) {
        transition(mode_,
                   std::string("refused: ") + reason + ": the e-stop latched by " + to_string(estop_source_) +
                       " is reset only from the sources in controller.operator.estop_reset." +
                       to_string(estop_source_),
                   time_ns, tick);
        return false;
      }
      estop_latched_ = false;
      stand_up_done_ = false;
      hold_ = false;
      transition(SafetyMode::kPassive, reason, time_ns, tick);
      return true;
  }
  return false;
}

void SafetyStateMachine::stand_up_complete(bool auto_policy, int64_t time_ns, int64_t tick) {
  if (mode_ != SafetyMode::kStandUp || stand_up_done_) return;
  stand_up_done_ = true;
  if (auto_policy && !hold_ && blocking_policy_.empty()) {
    transition(SafetyMode::kPolicy, "stand-up complete", time_ns, tick);
  }
}

void SafetyStateMachine::apply_fault(FaultReaction reaction, const std::string& reason, int64_t time_ns,
                                     int64_t tick) {
  if (mode_ != SafetyMode::kStandUp && mode_ != SafetyMode::kPolicy) return;
  switch (reaction) {
    case FaultReaction::kOff:
      return;
    case FaultReaction::kHoldPolicy:
      transition(mode_, reason, time_ns, tick);  // recorded; the policy stands on the hold command
      return;
    case FaultReaction::kHold:
      hold_ = true;
      if (mode_ == SafetyMode::kPolicy) {
        stand_up_done_ = false;
        transition(SafetyMode::kStandUp, reason, time_ns, tick);
      } else {
        transition(SafetyMode::kStandUp, reason, time_ns, tick);  // recorded: STAND_UP -> STAND_UP
      }
      return;
    case FaultReaction::kDamp:
      transition(SafetyMode::kDamp, reason, time_ns, tick);
      return;
    case FaultReaction::kPassive:
      stand_up_done_ = false;
      transition(SafetyMode::kPassive, reason, time_ns, tick);
      return;
  }
}

void SafetyStateMachine::set_blocking(const std::string& start_reason, const std::string& policy_reason) {
  blocking_start_ = start_reason;  // reserved: no allocation for typical reasons
  blocking_policy_ = policy_reason;
}

void SafetyStateMachine::transition(SafetyMode to, const std::string& reason, int64_t time_ns, int64_t tick) {
  const SafetyMode from = mode_;
  mode_ = to;
  last_reason_ = reason;
  if (events_.empty()) return;
  if (event_count_ == events_.size()) {
    // Full: drop the oldest so the latest transitions (the interesting ones) survive.
    event_head_ = (event_head_ + 1) % events_.size();
    --event_count_;
    ++dropped_events_;
  }
  SafetyEvent& event = events_[(event_head_ + event_count_) % events_.size()];
  event.time_ns = time_ns;
  event.tick = tick;
  event.from = from;
  event.to = to;
  event.reason = reason;
  ++event_count_;
}

bool SafetyStateMachine::pop_event(SafetyEvent* event) {
  if (event_count_ == 0) return false;
  SafetyEvent& slot = events_[event_head_];
  event->time_ns = slot.time_ns;
  event->tick = slot.tick;
  event->from = slot.from;
  event->to = slot.to;
  event->reason = slot.reason;  // copy, keeping the slot's capacity for reuse
  event_head_ = (event_head_ + 1) % events_.size();
  --event_count_;
  return true;
}

}  // namespace handoff
