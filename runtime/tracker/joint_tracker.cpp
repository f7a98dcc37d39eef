#include "tracker/joint_tracker.hpp"

#include <algorithm>
#include <cmath>

namespace handoff {

void JointTracker::configure(const RobotConfig& robot, const PolicyContract& contract, double stand_up_duration_s,
                             double damping_kd_scale) {
  const int n = robot.num_joints();
  default_pose_ = robot.default_pose();
  robot_kp_.assign(n, 0.0);
  robot_kd_.assign(n, 0.0);
  damping_kd_.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    robot_kp_[i] = robot.joints[i].kp;
    robot_kd_[i] = robot.joints[i].kd;
    damping_kd_[i] = damping_kd_scale * robot.joints[i].kd;
  }
  // Joints the policy does not drive keep the robot's gains.
  policy_kp_ = robot_kp_;
  policy_kd_ = robot_kd_;
  for (int i = 0; i < contract.num_actions(); ++i) {
    const int motor = robot.joint_index(contract.joint_names[i]);
    if (motor < 0) {
      throw ContractError("joint '" + contract.joint_names[i] + "' is not a joint of robot '" + robot.name + "' (" +
                          contract.source_path + ")");
    }
    policy_kp_[motor] = contract.kp[i];
    policy_kd_[motor] = contract.kd[i];
  }
  reset_policy_gains();
  stand_up_start_ = default_pose_;
  stand_up_duration_ns_ = static_cast<int64_t>(std::llround(stand_up_duration_s * 1e9));
  reset_targets();
}

void JointTracker::reset_targets() { targets_ = default_pose_; }

void JointTracker::set_targets(const double* motor_targets) {
  std::copy(motor_targets, motor_targets + targets_.size(), targets_.begin());
}

void JointTracker::set_policy_gains(const double* kp, const double* kd, const double* tau_ff) {
  std::copy(kp, kp + active_kp_.size(), active_kp_.begin());
  std::copy(kd, kd + active_kd_.size(), active_kd_.begin());
  std::copy(tau_ff, tau_ff + active_tau_ff_.size(), active_tau_ff_.begin());
}

void JointTracker::reset_policy_gains() {
  active_kp_ = policy_kp_;
  active_kd_ = policy_kd_;
  active_tau_ff_.assign(policy_kp_.size(), 0.0);
}

void JointTracker::begin_stand_up(const RobotState& state, int64_t time_ns) {
  for (size_t i = 0; i < stand_up_start_.size(); ++i) {
    // A non-finite reading must not become a target; start from the default instead.
    stand_up_start_[i] = std::isfinite(state.q[i]) ? state.q[i] : default_pose_[i];
  }
  stand_up_start_ns_ = time_ns;
}

bool JointTracker::write_stand_up(int64_t time_ns, JointCommand* command) const {
  double progress = 1.0;
  if (stand_up_duration_ns_ > 0) {
    progress = std::clamp(static_cast<double>(time_ns - stand_up_start_ns_) / static_cast<double>(stand_up_duration_ns_),
                          0.0, 1.0);
  }
  // Smoothstep: zero velocity at both ends, so the gains never see a step.
  const double blend = progress * progress * (3.0 - 2.0 * progress);
  for (size_t i = 0; i < default_pose_.size(); ++i) {
    command->q[i] = stand_up_start_[i] + blend * (default_pose_[i] - stand_up_start_[i]);
    command->dq[i] = 0.0;
    command->kp[i] = robot_kp_[i];
    command->kd[i] = robot_kd_[i];
    command->tau_ff[i] = 0.0;
  }
  return progress >= 1.0;
}

void JointTracker::write_policy(JointCommand* command) const {
  for (size_t i = 0; i < targets_.size(); ++i) {
    command->q[i] = targets_[i];
    command->dq[i] = 0.0;
    command->kp[i] = active_kp_[i];
    command->kd[i] = active_kd_[i];
    command->tau_ff[i] = active_tau_ff_[i];
  }
}

void JointTracker::write_damping(const RobotState& state, JointCommand* command) const {
  for (size_t i = 0; i < damping_kd_.size(); ++i) {
    const bool have_q = i < state.q.size() && std::isfinite(state.q[i]);
    command->q[i] = have_q ? state.q[i] : 0.0;  // kp is 0: q* only matters to drivers that log it
    command->dq[i] = 0.0;
    command->kp[i] = 0.0;
    command->kd[i] = damping_kd_[i];
    command->tau_ff[i] = 0.0;
  }
}

}  // namespace handoff
