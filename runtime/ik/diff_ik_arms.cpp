#include "ik/diff_ik_arms.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <limits>



namespace handoff {

DiffIkArms::DiffIkArms(const mjModel* model, const std::vector<std::string>& motor_joints,
                       const std::vector<int>& arm_motor_indices, const std::vector<double>& ready,
                       const DiffIkConfig& config, const std::string& root_body,
                       const std::array<std::string, 2>& wrist_bodies)
    : model_(model), tree_(model), config_(config), arm_motor_indices_(arm_motor_indices), ready_(ready) {
  if (arm_motor_indices.size() != ready.size()) throw IkError("diff-IK arms: one ready value per arm motor");
  if (arm_motor_indices.empty() || static_cast<int>(arm_motor_indices.size()) > BoxQp::kMaxVars) {
    throw IkError("diff-IK arms: between 1 and " + std::to_string(BoxQp::kMaxVars) + " arm motors");
  }
  if (config_.rate_hz <= 0.0 || config_.max_iters < 0) throw IkError("diff-IK arms: bad rate or iteration count");
  const int n = static_cast<int>(motor_joints.size());
  std::vector<int> joint(n);
  for (int i = 0; i < n; ++i) {
    joint[i] = mj_name2id(model_, mjOBJ_JOINT, motor_joints[i].c_str());
    if (joint[i] < 0) throw IkError("diff-IK arms: joint '" + motor_joints[i] + "' is not in the model");
  }
  std::vector<bool> is_arm(n, false);
  for (int i : arm_motor_indices_) {
    if (i < 0 || i >= n || is_arm[i]) throw IkError("diff-IK arms: arm motor index out of range or repeated");
    if (model_->jnt_type[joint[i]] != mjJNT_HINGE) throw IkError("diff-IK arms: arm joints must be hinges");
    is_arm[i] = true;
    arm_qadr_.push_back(model_->jnt_qposadr[joint[i]]);
  }
  for (int i = 0; i < n; ++i) {
    if (is_arm[i]) continue;
    other_motor_indices_.push_back(i);
    other_qadr_.push_back(model_->jnt_qposadr[joint[i]]);
    other_lo_.push_back(model_->jnt_range[2 * joint[i]]);
    other_hi_.push_back(model_->jnt_range[2 * joint[i] + 1]);
  }
  // QP variables in DoF order (mink's column order), each with its limits and ready value.
  std::vector<int> order(arm_motor_indices_.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return model_->jnt_dofadr[joint[arm_motor_indices_[a]]] < model_->jnt_dofadr[joint[arm_motor_indices_[b]]];
  });
  const int nv = static_cast<int>(order.size());
  var_lower_.resize(nv);
  var_upper_.resize(nv);
  var_ready_.resize(nv);
  for (int k = 0; k < nv; ++k) {
    const int j = joint[arm_motor_indices_[order[k]]];
    var_dof_.push_back(model_->jnt_dofadr[j]);
    var_qadr_.push_back(model_->jnt_qposadr[j]);
    const bool limited = model_->jnt_limited[j] != 0;
    var_lower_[k] = limited ? model_->jnt_range[2 * j] : -mjMAXVAL;
    var_upper_[k] = limited ? model_->jnt_range[2 * j + 1] : mjMAXVAL;
    var_ready_[k] = ready_[order[k]];
  }
  root_body_ = mj_name2id(model_, mjOBJ_BODY, root_body.c_str());
  if (root_body_ < 0) throw IkError("diff-IK arms: body '" + root_body + "' is not in the model");
  for (int k = 0; k < 2; ++k) {
    wrist_body_[k] = mj_name2id(model_, mjOBJ_BODY, wrist_bodies[k].c_str());
    if (wrist_body_[k] < 0) throw IkError("diff-IK arms: body '" + wrist_bodies[k] + "' is not in the model");
  }
  // The arm subtrees: each arm joint's body unless an arm joint above it already covers it.
  for (int a = 0; a < nv; ++a) {
    const int b = model_->dof_bodyid[var_dof_[a]];
    bool covered = false;
    for (int k = model_->body_parentid[b]; k > 0 && !covered; k = model_->body_parentid[k]) {
      covered = std::find(var_dof_.begin(), var_dof_.end(), tree_.dof(k)) != var_dof_.end() && tree_.dof(k) >= 0;
    }
    if (!covered) arm_subtrees_.push_back(b);
  }
  // Only the root's subtrees that hold the wrists or the targets' frame are ever read (the legs
  // are not, when the frame is the pelvis).
  for (int b = tree_.root() + 1; b < tree_.subtree_end(tree_.root()); ++b) {
    if (tree_.parent(b) != tree_.root()) continue;
    const auto inside = [&](int k) { return k >= b && k < tree_.subtree_end(b); };
    if (inside(wrist_body_[0]) || inside(wrist_body_[1]) || inside(root_body_)) posed_subtrees_.push_back(b);
  }
  qpos_.assign(model_->qpos0, model_->qpos0 + model_->nq);
  jacp_.assign(3 * model_->nv, 0.0);
  q_call_.assign(model_->nq, 0.0);
  output_.assign(arm_motor_indices_.size(), 0.0);
  filtered_.assign(arm_motor_indices_.size(), 0.0);
  // The QP splits into independent blocks: H couples two variables only through a wrist both
  // move (the damping and posture terms are diagonal, the limits a box). Variables moving the
  // same wrist are one block; those moving neither wrist form one more.
  std::vector<int> mask(nv, 0);
  for (int a = 0; a < nv; ++a) {
    const int b = model_->dof_bodyid[var_dof_[a]];
    for (int w = 0; w < 2; ++w) {
      for (int k = wrist_body_[w]; k > 0; k = model_->body_parentid[k]) {
        if (k == b) mask[a] |= 1 << w;
      }
    }
  }
  const bool shared = std::find(mask.begin(), mask.end(), 3) != mask.end();
  var_block_.assign(nv, 0);
  var_local_.assign(nv, 0);
  std::array<int, 4> block_of{-1, -1, -1, -1};
  for (int a = 0; a < nv; ++a) {
    const int key = shared && mask[a] != 0 ? 3 : mask[a];
    if (block_of[key] < 0) {
      block_of[key] = static_cast<int>(blocks_.size());
      blocks_.emplace_back();
    }
    Block& block = blocks_[block_of[key]];
    var_block_[a] = block_of[key];
    var_local_[a] = block.size++;
    for (int w = 0; w < 2; ++w) {
      if (mask[a] & (1 << w)) wrist_vars_[w].push_back(a);
    }
  }
  for (Block& block : blocks_) {
    const int m = block.size;
    block.H.resize(m, m);
    block.g.resize(m);
    block.lb.resize(m);
    block.ub.resize(m);
    block.dq.resize(m);
  }
  dq_.resize(nv);
  reset(nullptr);
}

DiffIkArms::~DiffIkArms() = default;

void DiffIkArms::set_frozen(const double* q_motor) {
  // A frozen joint outside its limit is clipped just inside (as the Python adapter does):
  // it never moves, so this is only kinematic.
  for (size_t k = 0; k < other_qadr_.size(); ++k) {
    const double v = q_motor[other_motor_indices_[k]];
    const double lo = other_lo_[k], hi = other_hi_[k];
    qpos_[other_qadr_[k]] = hi > lo ? std::clamp(v, lo + 1e-6, hi - 1e-6) : v;
  }
}

void DiffIkArms::update_kinematics() {
  // The root stays where qpos0 puts it: the targets are in the root body's frame.
  const int a = model_->jnt_qposadr[0];
  tree_.set_root(Eigen::Vector3d(qpos_[a], qpos_[a + 1], qpos_[a + 2]), quat_to_rotation(&qpos_[a + 3]));
  for (int b : posed_subtrees_) tree_.forward_subtree(b, qpos_.data());
}

void DiffIkArms::update_arms() {
  for (int b : arm_subtrees_) tree_.forward_subtree(b, qpos_.data());
}

void DiffIkArms::reset(const double* q_motor) {
  std::copy(model_->qpos0, model_->qpos0 + model_->nq, qpos_.begin());
  if (q_motor != nullptr) set_frozen(q_motor);
  for (size_t k = 0; k < arm_qadr_.size(); ++k) qpos_[arm_qadr_[k]] = ready_[k];
  update_kinematics();
  output_ = ready_;
  filtered_ = ready_;
}

bool DiffIkArms::set_targets(const double* left, const double* right) {
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(left[k]) || !std::isfinite(right[k])) return false;
  }
  targets_[0] = Eigen::Vector3d(left[0], left[1], left[2]);
  targets_[1] = Eigen::Vector3d(right[0], right[1], right[2]);
  return true;
}

void DiffIkArms::world_errors(std::array<Eigen::Vector3d, 2>& e) const {
  const Eigen::Matrix3d& R = tree_.rot(root_body_);
  const Eigen::Vector3d& p = tree_.pos(root_body_);
  for (int k = 0; k < 2; ++k) e[k] = tree_.pos(wrist_body_[k]) - (p + R * targets_[k]);
}

std::array<double, 2> DiffIkArms::errors() const {
  std::array<Eigen::Vector3d, 2> e;
  world_errors(e);
  return {e[0].norm(), e[1].norm()};
}

std::vector<double> DiffIkArms::qpos() const { return qpos_; }

const std::vector<double>& DiffIkArms::step(const double* q_motor) {
  const DiffIkConfig& c = config_;
  const int nv = static_cast<int>(var_dof_.size());
  const double dt = 1.0 / c.rate_hz;
  ++stats_.calls;
  if (q_motor != nullptr) set_frozen(q_motor);
  update_kinematics();
  std::copy(qpos_.begin(), qpos_.end(), q_call_.begin());
  const double c2 = c.wrist_cost * c.wrist_cost;
  const double p2 = c.posture_cost * c.posture_cost;
  std::array<Eigen::Vector3d, 2> e;
  double previous = std::numeric_limits<double>::infinity();
  for (int it = 0; it < c.max_iters; ++it) {
    world_errors(e);
    const double worst = std::max(e[0].norm(), e[1].norm());
    if (worst < c.pos_tol || previous - worst < c.stall_tol) break;
    previous = worst;
    // Objective and limit box (see the header), block by block.
    for (Block& block : blocks_) {
      block.H.setZero();
      block.g.setZero();
    }
    double mu = 0.0;
    for (int w = 0; w < 2; ++w) {
      tree_.jacobian(wrist_body_[w], tree_.pos(wrist_body_[w]), jacp_.data(), nullptr);
      for (int a : wrist_vars_[w]) {
        Block& block = blocks_[var_block_[a]];
        const int la = var_local_[a], da = var_dof_[a];
        const double ja0 = jacp_[da], ja1 = jacp_[model_->nv + da], ja2 = jacp_[2 * model_->nv + da];
        block.g[la] += c2 * (ja0 * e[w][0] + ja1 * e[w][1] + ja2 * e[w][2]);
        for (int b : wrist_vars_[w]) {
          const int db = var_dof_[b];
          block.H(la, var_local_[b]) +=
              c2 * (ja0 * jacp_[db] + ja1 * jacp_[model_->nv + db] + ja2 * jacp_[2 * model_->nv + db]);
        }
      }
      mu += c.lm_damping * c2 * e[w].squaredNorm();
    }
    for (int a = 0; a < nv; ++a) {
      Block& block = blocks_[var_block_[a]];
      const int la = var_local_[a];
      const double q = qpos_[var_qadr_[a]];
      block.g[la] += p2 * (q - var_ready_[a]);
      block.H(la, la) += p2 + c.solver_damping + mu;
      block.lb[la] = c.limit_gain * (var_lower_[a] - q);
      block.ub[la] = c.limit_gain * (var_upper_[a] - q);
    }
    bool solved = true;
    for (Block& block : blocks_) {
      solved = solved && block.qp.solve(block.H, block.g, block.lb, block.ub, block.dq) == BoxQp::Status::kSolved;
    }
    if (!solved) {
      // Hold the last target: undo this call's partial steps.
      ++stats_.infeasible;
      std::copy(q_call_.begin(), q_call_.end(), qpos_.begin());
      update_kinematics();
      break;
    }
    for (int a = 0; a < nv; ++a) dq_[a] = blocks_[var_block_[a]].dq[var_local_[a]];
    ++stats_.iterations;
    const double biggest = dq_.cwiseAbs().maxCoeff();
    if (c.max_step_rad > 0.0 && biggest > c.max_step_rad) dq_ *= c.max_step_rad / biggest;
    // mink integrates the step as a velocity dq/dt over dt (mj_integratePos, which for a hinge
    // adds velocity x dt): same arithmetic, same rounding.
    for (int a = 0; a < nv; ++a) qpos_[var_qadr_[a]] += (dq_[a] / dt) * dt;
    update_arms();
    if (dq_.norm() < c.step_tol) break;
  }
  for (size_t k = 0; k < arm_qadr_.size(); ++k) output_[k] = qpos_[arm_qadr_[k]];
  if (c.lowpass_tau_s > 0.0) {
    const double alpha = dt / (c.lowpass_tau_s + dt);
    for (size_t k = 0; k < output_.size(); ++k) filtered_[k] += alpha * (output_[k] - filtered_[k]);
  } else {
    filtered_ = output_;
  }
  return filtered_;
}

}  // namespace handoff
