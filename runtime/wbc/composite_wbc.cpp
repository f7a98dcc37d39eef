#include "wbc/composite_wbc.hpp"

#include <mujoco/mujoco.h>

#include "common/robot_model.hpp"

#include <algorithm>
#include <cmath>

namespace handoff {

const char* to_string(WbcMode mode) {
  switch (mode) {
    case WbcMode::kLocomotion: return "locomotion";
    case WbcMode::kToStance: return "to_stance";
    case WbcMode::kStance: return "stance";
    case WbcMode::kToLocomotion: return "to_locomotion";
  }
  return "?";
}

const char* to_string(WbcHold hold) {
  switch (hold) {
    case WbcHold::kNone: return "none";
    case WbcHold::kStance: return "stance";
    case WbcHold::kRising: return "rising";
    case WbcHold::kBlending: return "blending";
  }
  return "?";
}

CompositeWbc::CompositeWbc() = default;

CompositeWbc::~CompositeWbc() {
  ik_.reset();  // these borrow the model
  stance_.reset();
  gravity_tree_.reset();
  if (model_ != nullptr) mj_deleteModel(model_);
}

void CompositeWbc::configure(const RobotConfig& robot, const PolicyContract& contract) {
  WbcSpec spec = WbcSpec::parse(contract, robot);
  configured_ = false;  // until every part below is built: a throw leaves it unusable, not half old
  const std::string path = resolve_model_path(robot.mjcf);
  mjModel* model = load_robot_model(robot);  // with the payload the robot carries (grippers, compute)
  if (model_ != nullptr) {
    ik_.reset();
    stance_.reset();
    gravity_tree_.reset();
    mj_deleteModel(model_);
  }
  model_ = model;
  gravity_qpos_.assign(model_->qpos0, model_->qpos0 + model_->nq);
  gravity_qfrc_.assign(model_->nv, 0.0);
  joint_qadr_.assign(robot.num_joints(), 0);
  joint_dofadr_.assign(robot.num_joints(), 0);
  for (int i = 0; i < robot.num_joints(); ++i) {
    const int j = mj_name2id(model_, mjOBJ_JOINT, robot.joints[i].name.c_str());
    if (j < 0) throw ContractError(contract.source_path + ": joint '" + robot.joints[i].name + "' is not in " + path);
    joint_qadr_[i] = model_->jnt_qposadr[j];
    joint_dofadr_[i] = model_->jnt_dofadr[j];
  }

  const int n = robot.num_joints();
  arm_motors_.clear();
  for (const std::string& joint : spec.arms.joints) arm_motors_.push_back(robot.joint_index(joint));
  masked_motors_.clear();
  masked_policy_.clear();
  for (const std::string& joint : spec.mask.joints) {
    masked_motors_.push_back(robot.joint_index(joint));
    for (int i = 0; i < contract.num_actions(); ++i) {
      if (contract.joint_names[i] == joint) masked_policy_.push_back(i);
    }
  }
  ik_ = std::make_unique<DiffIkArms>(model_, robot.joint_names(), arm_motors_, spec.arms.ready, spec.arms.ik,
                                     spec.arms.root_body, spec.arms.wrist_bodies);
  // Every tree of the composite shares the IK's constant description (one copy in cache).
  gravity_tree_ = std::make_unique<RigidTree>(ik_->kinematics());
  default_pose_ = robot.default_pose();
  soft_lo_.assign(n, 0.0);
  soft_hi_.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    soft_lo_[i] = robot.joints[i].soft_pos_limit[0];
    soft_hi_[i] = robot.joints[i].soft_pos_limit[1];
  }
  contract_kp_.assign(n, 0.0);
  contract_kd_.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    contract_kp_[i] = robot.joints[i].kp;
    contract_kd_[i] = robot.joints[i].kd;
  }
  for (int i = 0; i < contract.num_actions(); ++i) {
    const int motor = robot.joint_index(contract.joint_names[i]);
    contract_kp_[motor] = contract.kp[i];
    contract_kd_[motor] = contract.kd[i];
  }
  arm_kp_ = contract_kp_;
  arm_kd_ = contract_kd_;
  for (int m : arm_motors_) {
    arm_kp_[m] *= spec.arms.kp_scale;
    arm_kd_[m] *= spec.arms.kd_scale;
  }
  masked_state_.resize(n);
  masked_action_.assign(contract.num_actions(), 0.0);
  q_measured_.assign(n, 0.0);
  dq_measured_.assign(n, 0.0);
  stance_.reset();
  body_motors_.clear();
  if (spec.stance.enabled) {
    stance_ = std::make_unique<StanceSolver>(model_, robot.joint_names(), contract_kp_, contract_kd_,
                                             spec.stance.solver, &ik_->kinematics());
    for (int m = 0; m < n; ++m) {
      if (std::find(arm_motors_.begin(), arm_motors_.end(), m) == arm_motors_.end()) body_motors_.push_back(m);
    }
  }
  stance_q_.assign(n, 0.0);
  stance_kp_ = contract_kp_;
  stance_kd_ = contract_kd_;
  stance_ff_.assign(n, 0.0);
  gravity_.assign(n, 0.0);
  arm_targets_.assign(arm_motors_.size(), 0.0);
  arm_ff_.assign(n, 0.0);
  status_ = WbcStatus{};
  nominal_height_ = contract.command.hold[kHeight];
  status_.height_target = nominal_height_;
  spec_ = std::move(spec);
  configured_ = true;
}

void CompositeWbc::measure(const RobotState& state) {
  // Non-finite readings never reach the solvers (the fault monitor damps on them anyway).
  for (size_t i = 0; i < q_measured_.size(); ++i) {
    q_measured_[i] = std::isfinite(state.q[i]) ? state.q[i] : default_pose_[i];
    dq_measured_[i] = std::isfinite(state.dq[i]) ? state.dq[i] : 0.0;
  }
}

double CompositeWbc::blend_weight() const {
  const double span = spec_.stance.blend_s;
  const double x = span > 0.0 ? std::clamp(blend_time_ / span, 0.0, 1.0) : 1.0;
  const double smooth = x * x * (3.0 - 2.0 * x);  // no step in target or gain at either end
  switch (status_.mode) {
    case WbcMode::kLocomotion: return 0.0;
    case WbcMode::kToStance: return smooth;
    case WbcMode::kStance: return 1.0;
    case WbcMode::kToLocomotion: return 1.0 - smooth;
  }
  return 0.0;
}

void CompositeWbc::reset(const RobotState& state) {
  measure(state);
  blend_time_ = 0.0;
  ik_->reset(spec_.arms.frozen == ArmIkSpec::Frozen::kNominal ? default_pose_.data() : q_measured_.data());
  const WbcStatus counters = status_;
  status_ = WbcStatus{};
  status_.height_target = nominal_height_;
  status_.wrist_targets_rejected = counters.wrist_targets_rejected;
  status_.stance_failures = counters.stance_failures;
}

const RobotState& CompositeWbc::observed_state(const RobotState& state) {
  if (masked_motors_.empty()) return state;
  // Element copies into buffers sized in configure(): no allocation.
  masked_state_.time_ns = state.time_ns;
  masked_state_.tick = state.tick;
  masked_state_.imu = state.imu;
  std::copy(state.q.begin(), state.q.end(), masked_state_.q.begin());
  std::copy(state.dq.begin(), state.dq.end(), masked_state_.dq.begin());
  std::copy(state.tau.begin(), state.tau.end(), masked_state_.tau.begin());
  for (int m : masked_motors_) {
    if (spec_.mask.joint_pos == MaskValue::kDefault) masked_state_.q[m] = default_pose_[m];
    if (spec_.mask.joint_pos == MaskValue::kZero) masked_state_.q[m] = 0.0;
    if (spec_.mask.joint_vel == MaskValue::kZero) masked_state_.dq[m] = 0.0;
  }
  return masked_state_;
}

const double* CompositeWbc::observed_last_action(const double* last_action) {
  if (spec_.mask.last_action == MaskValue::kKeep || masked_policy_.empty()) return last_action;
  std::copy(last_action, last_action + masked_action_.size(), masked_action_.begin());
  for (int i : masked_policy_) masked_action_[i] = 0.0;
  return masked_action_.data();
}

bool CompositeWbc::begin_step(const RobotState& state, const CommandVector& command, CommandVector* base_command) {
  *base_command = command;
  measure(state);
  if (!stance_) {
    status_.mode = WbcMode::kLocomotion;
    status_.hold = WbcHold::kNone;
    status_.blend = 0.0;
    return false;
  }
  const StanceSpec& st = spec_.stance;
  const double dt = st.solver.policy_dt;
  const double speed = std::sqrt(command[kVx] * command[kVx] + command[kVy] * command[kVy] + command[kWz] * command[kWz]);
  const bool moving = speed >= st.velocity_gate;
  const double z = std::clamp(command[kHeight], st.min_height, st.max_height);
  const bool low = st.nominal_height - z > st.height_gate;
  status_.pelvis_height = stance_->pelvis_height(q_measured_.data(), state.imu.quat_wxyz);
  bool restart = false;
  switch (status_.mode) {
    case WbcMode::kLocomotion:
      if (low && !moving) {
        stance_->reset(q_measured_.data(), state.imu.quat_wxyz);
        std::copy(q_measured_.begin(), q_measured_.end(), stance_q_.begin());
        std::copy(contract_kp_.begin(), contract_kp_.end(), stance_kp_.begin());
        std::copy(contract_kd_.begin(), contract_kd_.end(), stance_kd_.begin());
        std::fill(stance_ff_.begin(), stance_ff_.end(), 0.0);
        entry_height_ = std::isfinite(status_.pelvis_height) ? status_.pelvis_height : st.nominal_height;
        status_.mode = WbcMode::kToStance;
        blend_time_ = 0.0;
      }
      break;
    case WbcMode::kToStance:
      blend_time_ += dt;
      if (blend_time_ >= st.blend_s) status_.mode = WbcMode::kStance;
      break;
    case WbcMode::kStance:
      // NaN height (bad IMU/joints) compares false: stays in stance, the safe side.
      if ((!low || moving) && status_.pelvis_height >= st.nominal_height - st.return_tolerance) {
        status_.mode = WbcMode::kToLocomotion;
        blend_time_ = 0.0;
        restart = true;  // the base policy restarts as at POLICY entry, from an upright pose
      }
      break;
    case WbcMode::kToLocomotion:
      blend_time_ += dt;
      if (blend_time_ >= st.blend_s) status_.mode = WbcMode::kLocomotion;
      break;
  }
  // The stance's height: the entry height until the walker has let go, then the command,
  // nominal whenever a velocity waits or the walker is taking over again.
  switch (status_.mode) {
    case WbcMode::kLocomotion: status_.height_target = st.nominal_height; break;
    case WbcMode::kToStance: status_.height_target = entry_height_; break;
    case WbcMode::kStance: status_.height_target = (low && !moving) ? z : st.nominal_height; break;
    case WbcMode::kToLocomotion: status_.height_target = st.nominal_height; break;
  }
  if (status_.mode == WbcMode::kLocomotion) {
    status_.hold = WbcHold::kNone;
  } else {
    status_.hold = status_.mode == WbcMode::kToLocomotion ? WbcHold::kBlending
                   : moving                               ? WbcHold::kRising
                                                          : WbcHold::kStance;
    (*base_command)[kVx] = 0.0;
    (*base_command)[kVy] = 0.0;
    (*base_command)[kWz] = 0.0;
  }
  status_.blend = blend_weight();
  return restart;
}

void CompositeWbc::solve(const RobotState& state, const CommandVector& command) {
  // q_measured_ / dq_measured_ are this step's: begin_step() measured the same state.
  if (!ik_->set_targets(command.data() + kLeftWristX, command.data() + kRightWristX)) {
    ++status_.wrist_targets_rejected;
  }
  const bool nominal = spec_.arms.frozen == ArmIkSpec::Frozen::kNominal;
  const std::vector<double>& arm = ik_->step(nominal ? default_pose_.data() : q_measured_.data());
  for (size_t k = 0; k < arm_motors_.size(); ++k) {
    const int m = arm_motors_[k];
    arm_targets_[k] = std::clamp(arm[k], soft_lo_[m], soft_hi_[m]);
  }
  status_.ik_error = ik_->errors();
  std::fill(arm_ff_.begin(), arm_ff_.end(), 0.0);
  if (spec_.arms.gravity_feedforward) arm_gravity(state, arm_ff_.data());
  if (!stance_ || status_.mode == WbcMode::kLocomotion) return;
  // On a failed solve the previous solution, gains and feed-forward stay (never zeroed).
  const bool solved = stance_->solve(status_.height_target, q_measured_.data(), dq_measured_.data(),
                                     state.imu.quat_wxyz, state.imu.gyro, stance_q_.data(), stance_kp_.data(),
                                     stance_kd_.data(), stance_ff_.data());
  if (!solved) ++status_.stance_failures;
}

void CompositeWbc::compose(double* targets, double* kp, double* kd, double* tau_ff) {
  for (size_t k = 0; k < arm_motors_.size(); ++k) targets[arm_motors_[k]] = arm_targets_[k];
  std::copy(arm_kp_.begin(), arm_kp_.end(), kp);
  std::copy(arm_kd_.begin(), arm_kd_.end(), kd);
  std::copy(arm_ff_.begin(), arm_ff_.end(), tau_ff);
  if (!stance_ || status_.mode == WbcMode::kLocomotion) return;
  const double w = status_.blend;
  for (int m : body_motors_) {
    targets[m] = std::clamp((1.0 - w) * targets[m] + w * stance_q_[m], soft_lo_[m], soft_hi_[m]);
    kp[m] = (1.0 - w) * kp[m] + w * stance_kp_[m];
    kd[m] = (1.0 - w) * kd[m] + w * stance_kd_[m];
    tau_ff[m] = w * stance_ff_[m];
  }
}

void CompositeWbc::arm_gravity(const RobotState& state, double* tau_ff) {
  // begin_step() has posed the measured configuration for the stance's height check: its
  // gravity is the same and costs no second pass.
  if (stance_ && stance_->measured_gravity(q_measured_.data(), state.imu.quat_wxyz, gravity_.data())) {
    for (int m : arm_motors_) tau_ff[m] = gravity_[m];
  } else {
    gravity_torques(state, tau_ff);
  }
}

void CompositeWbc::gravity_torques(const RobotState& state, double* tau_ff) {
  // Static gravity torques at the measured configuration, the root oriented as the IMU says
  // (the G1's IMU sits in the pelvis; upright when the reading is unusable).
  const std::array<double, 4>& quat = state.imu.quat_wxyz;
  const double norm = std::sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (std::isfinite(norm) && norm > 0.5) R = quat_to_rotation(quat.data());
  for (size_t i = 0; i < joint_qadr_.size(); ++i) gravity_qpos_[joint_qadr_[i]] = q_measured_[i];
  gravity_tree_->forward(Eigen::Vector3d::Zero(), R, gravity_qpos_.data());
  gravity_tree_->subtree_com(gravity_tree_->root());
  gravity_tree_->gravity_bias(gravity_qfrc_.data());
  for (int m : arm_motors_) {
    const double tau = gravity_qfrc_[joint_dofadr_[m]];
    tau_ff[m] = std::isfinite(tau) ? tau : 0.0;
  }
}

}  // namespace handoff
