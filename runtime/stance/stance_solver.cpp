#include "stance/stance_solver.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/robot_config.hpp"  // ConfigError

namespace handoff {
namespace {

// The orientation the test entry points evaluate the measured pose with (the upper body's
// moment in the pelvis frame does not depend on it).
constexpr std::array<double, 4> kUpright{1.0, 0.0, 0.0, 0.0};

bool finite(const double* v, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) return false;
  }
  return true;
}

template <size_t N>
bool finite(const std::array<double, N>& v) {
  return finite(v.data(), static_cast<int>(N));
}

Eigen::Matrix3d rot_z(double yaw) {
  Eigen::Matrix3d R;
  const double c = std::cos(yaw), s = std::sin(yaw);
  R << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return R;
}

// Solves A X = B in place (B becomes X, A is destroyed) by Gaussian elimination with partial
// pivoting. False when a pivot falls below 1e-6 x the largest entry of A (near singular).
// Written out for the small fixed sizes here: Eigen's general LU and triangular solves go
// through its dynamic-size kernels and cost several times as much.
template <int N, int K>
bool gauss_solve(Eigen::Matrix<double, N, N>& A, Eigen::Matrix<double, N, K>& B) {
  const double floor = 1e-6 * A.cwiseAbs().maxCoeff();
  for (int k = 0; k < N; ++k) {
    int p = k;
    for (int i = k + 1; i < N; ++i) {
      if (std::abs(A(i, k)) > std::abs(A(p, k))) p = i;
    }
    if (!(std::abs(A(p, k)) > floor)) return false;
    if (p != k) {
      A.row(k).swap(A.row(p));
      B.row(k).swap(B.row(p));
    }
    const double inv = 1.0 / A(k, k);
    for (int i = k + 1; i < N; ++i) {
      const double f = A(i, k) * inv;
      for (int j = k + 1; j < N; ++j) A(i, j) -= f * A(k, j);
      for (int j = 0; j < K; ++j) B(i, j) -= f * B(k, j);
    }
  }
  for (int k = N - 1; k >= 0; --k) {
    for (int j = 0; j < K; ++j) {
      double v = B(k, j);
      for (int i = k + 1; i < N; ++i) v -= A(k, i) * B(i, j);
      B(k, j) = v / A(k, k);
    }
  }
  return true;
}

void require(bool ok, const std::string& what) {
  if (!ok) throw ConfigError("stance: " + what);
}

}  // namespace

StanceSolver::StanceSolver(const mjModel* model, const std::vector<std::string>& motor_joints,
                           const std::vector<double>& kp, const std::vector<double>& kd, const StanceConfig& config,
                           const RigidTree* kinematics)
    : model_(model),
      tree_(kinematics != nullptr ? *kinematics : RigidTree(model)),
      measured_tree_(tree_),
      config_(config) {
  const StanceConfig& c = config_;
  require(kinematics == nullptr || kinematics->model() == model, "the shared kinematics describe another model");
  require(static_cast<int>(motor_joints.size()) == kJoints, "need 29 motor joints");
  require(kp.size() == motor_joints.size() && kd.size() == motor_joints.size(), "need one kp and kd per joint");
  for (size_t i = 0; i < kp.size(); ++i) require(kp[i] > 0.0 && kd[i] >= 0.0, "training gains must be kp > 0, kd >= 0");
  require(std::isfinite(c.min_height) && std::isfinite(c.max_height) && c.min_height > 0.0 &&
              c.min_height < c.max_height && c.nominal_height >= c.min_height && c.nominal_height <= c.max_height,
          "heights must satisfy 0 < min_height <= nominal_height <= max_height");
  require(c.height_rate > 0.0 && c.policy_dt > 0.0, "height_rate and policy_dt must be positive");
  for (double s : {c.kp_scale_legs, c.kd_scale_legs, c.kp_scale_waist, c.kd_scale_waist, c.kp_scale_arms,
                   c.kd_scale_arms}) {
    require(std::isfinite(s) && s > 0.0, "gain scales must be positive");
  }
  require(std::isfinite(c.com_offset_x) && std::abs(c.com_offset_x) < 0.1, "com_offset_x must be within 0.1 m");
  require(finite(c.waist_targets), "waist_targets must be finite");
  require(c.com_damping >= 0.0 && c.com_velocity_tau >= 0.0, "com_damping and com_velocity_tau must be >= 0");
  require(c.max_iters >= 1 && c.tolerance > 0.0 && c.accept_tolerance >= c.tolerance && c.max_step > 0.0,
          "need max_iters >= 1, 0 < tolerance <= accept_tolerance, max_step > 0");

  require(model_->njnt > 0 && model_->jnt_type[0] == mjJNT_FREE, "model has no free root joint");
  root_body_ = tree_.root();
  root_dadr_ = tree_.root_dof();
  for (int i = 0; i < kJoints; ++i) {
    const int j = mj_name2id(model_, mjOBJ_JOINT, motor_joints[i].c_str());
    require(j >= 0, "joint '" + motor_joints[i] + "' is not in the model");
    require(model_->jnt_type[j] == mjJNT_HINGE, "joint '" + motor_joints[i] + "' is not a hinge");
    qadr_[i] = model_->jnt_qposadr[j];
    dadr_[i] = model_->jnt_dofadr[j];
  }
  auto motor_of = [&](const char* name) {
    const auto it = std::find(motor_joints.begin(), motor_joints.end(), name);
    require(it != motor_joints.end(), std::string("no motor joint '") + name + "'");
    return static_cast<int>(it - motor_joints.begin());
  };
  is_arm_.fill(true);
  for (int k = 0; k < 12; ++k) {
    leg_[k] = motor_of(kLegJoints[k]);
    is_arm_[leg_[k]] = false;
    const int j = mj_name2id(model_, mjOBJ_JOINT, kLegJoints[k]);
    leg_body_of_[k] = model_->jnt_bodyid[j];
    const bool limited = model_->jnt_limited[j] != 0;
    leg_lo_[k] = limited ? model_->jnt_range[2 * j] : -mjMAXVAL;
    leg_hi_[k] = limited ? model_->jnt_range[2 * j + 1] : mjMAXVAL;
  }
  for (int k = 0; k < 3; ++k) {
    waist_[k] = motor_of(kWaistJoints[k]);
    is_arm_[waist_[k]] = false;
  }
  require(c.ankle_pitch_min > std::max(leg_lo_[4], leg_lo_[10]) && c.ankle_pitch_min < 0.0,
          "ankle_pitch_min must lie between the ankle pitch stop and 0");
  for (int i = 0; i < kJoints; ++i) {
    const bool waist = std::find(waist_.begin(), waist_.end(), i) != waist_.end();
    kp_[i] = kp[i] * (is_arm_[i] ? c.kp_scale_arms : waist ? c.kp_scale_waist : c.kp_scale_legs);
    kd_[i] = kd[i] * (is_arm_[i] ? c.kd_scale_arms : waist ? c.kd_scale_waist : c.kd_scale_legs);
  }

  const char* feet[2] = {"left_ankle_roll_link", "right_ankle_roll_link"};
  for (int k = 0; k < 2; ++k) {
    foot_body_[k] = mj_name2id(model_, mjOBJ_BODY, feet[k]);
    require(foot_body_[k] >= 0, std::string("no body ") + feet[k]);
  }
  // Sole rectangle from the left foot's capsules (segment end points, bottom = z - radius),
  // as the CoP filter does; the feet are mirror images.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = Eigen::Vector3d::Constant(-1e9);
  double radius = 0.0;
  for (int g = 0; g < model_->ngeom; ++g) {
    if (model_->geom_bodyid[g] != foot_body_[0] || model_->geom_type[g] != mjGEOM_CAPSULE) continue;
    double r[9];
    mju_quat2Mat(r, model_->geom_quat + 4 * g);
    for (int s = -1; s <= 1; s += 2) {
      for (int a = 0; a < 3; ++a) {
        const double p = model_->geom_pos[3 * g + a] + s * r[3 * a + 2] * model_->geom_size[3 * g + 1];
        lo[a] = std::min(lo[a], p);
        hi[a] = std::max(hi[a], p);
      }
    }
    radius = model_->geom_size[3 * g];
  }
  require(radius > 0.0, "no foot capsules on left_ankle_roll_link");
  const double sole_z = lo[2] - radius;
  // Sole centre: middle of the rectangle along the foot, on the foot's axis across it.
  sole_local_ = Eigen::Vector3d(0.5 * (lo[0] + hi[0]), 0.0, sole_z);
  corners_local_ << lo[0], lo[1], sole_z, hi[0], lo[1], sole_z, hi[0], hi[1], sole_z, lo[0], hi[1], sole_z;

  // Each leg is the subtree of its first joint's body: its six joints, the foot at its end, no
  // other motor joint (a Newton step recomputes the legs alone).
  for (int side = 0; side < 2; ++side) {
    const int first = leg_body_of_[6 * side];
    require(tree_.parent(first) == root_body_, std::string(kLegJoints[6 * side]) + " does not hang from the root");
    leg_body_[side] = first;
    const auto inside = [&](int b) { return b >= first && b < tree_.subtree_end(first); };
    require(inside(foot_body_[side]), std::string(feet[side]) + " is not below " + kLegJoints[6 * side]);
    for (int i = 0; i < kJoints; ++i) {
      const int b = model_->jnt_bodyid[mj_name2id(model_, mjOBJ_JOINT, motor_joints[i].c_str())];
      const bool own = std::find(leg_.begin() + 6 * side, leg_.begin() + 6 * side + 6, i) != leg_.begin() + 6 * side + 6;
      require(inside(b) == own, "the " + std::string(side == 0 ? "left" : "right") + " leg's subtree must hold its six joints alone");
    }
  }
  // The upper body (the pelvis and its subtrees but the legs) for the CoM: only the waist
  // joints' bodies and their ancestors move with the waist targets; every other body is rigid,
  // given the measured arms, on its nearest such ancestor (or the pelvis), so its share of
  // the mass moment is taken from the measured pose in that body's frame.
  const auto in_leg = [&](int b) {
    for (int side = 0; side < 2; ++side) {
      if (b >= leg_body_[side] && b < tree_.subtree_end(leg_body_[side])) return true;
    }
    return false;
  };
  std::vector<bool> waist_chain(model_->nbody, false);
  for (int k = 0; k < 3; ++k) {
    for (int b = model_->jnt_bodyid[mj_name2id(model_, mjOBJ_JOINT, kWaistJoints[k])]; b != root_body_;
         b = tree_.parent(b)) {
      waist_chain[b] = true;
    }
  }
  rigid_anchors_.push_back({root_body_, 0.0, Eigen::Vector3d::Zero()});
  std::vector<int> anchor_of(model_->nbody, -1);
  anchor_of[root_body_] = 0;
  for (int b = root_body_; b < tree_.subtree_end(root_body_); ++b) {
    if (in_leg(b)) continue;
    upper_mass_ += tree_.mass(b);
    if (waist_chain[b]) {
      waist_bodies_.push_back(b);
      anchor_of[b] = static_cast<int>(rigid_anchors_.size());
      rigid_anchors_.push_back({b, 0.0, Eigen::Vector3d::Zero()});
    } else {
      const int a = b == root_body_ ? 0 : anchor_of[tree_.parent(b)];
      anchor_of[b] = a;
      rigid_anchors_[a].mass += tree_.mass(b);
      rigid_bodies_.push_back({b, a});
    }
  }
  qpos_.assign(model_->qpos0, model_->qpos0 + model_->nq);
  jacp_.assign(3 * model_->nv, 0.0);
  jacr_.assign(3 * model_->nv, 0.0);
  jcom_.assign(3 * model_->nv, 0.0);
  qfrc_.assign(model_->nv, 0.0);
}

StanceSolver::~StanceSolver() = default;

void StanceSolver::load_measured(const double* q_motor, const std::array<double, 4>& quat, Measured level) {
  // NaN compares unequal, so a non-finite pose is never taken for the loaded one.
  const bool same = measured_ != Measured::kNone && quat == measured_quat_ &&
                    std::equal(q_motor, q_motor + kJoints, measured_q_.begin());
  if (!same) {
    for (int i = 0; i < kJoints; ++i) qpos_[qadr_[i]] = q_motor[i];
    measured_tree_.forward(Eigen::Vector3d::Zero(), quat_to_rotation(quat.data()), qpos_.data());
    std::copy(q_motor, q_motor + kJoints, measured_q_.begin());
    measured_quat_ = quat;
    measured_ = Measured::kKinematics;
  }
  if (level == Measured::kGravity && measured_ != Measured::kGravity) {
    measured_tree_.subtree_com(root_body_);
    measured_tree_.gravity_bias(qfrc_.data());
    measured_ = Measured::kGravity;
  }
}

void StanceSolver::load_upper_body(const double* q_motor, const std::array<double, 4>& quat) {
  load_measured(q_motor, quat, Measured::kKinematics);
  // Each rigid part's mass moment about its anchor in the measured pose (world frame there;
  // turned into the anchor's frame below).
  for (RigidAnchor& a : rigid_anchors_) a.moment.setZero();
  for (const RigidBody& rb : rigid_bodies_) {
    const int a = rigid_anchors_[rb.anchor].body;
    rigid_anchors_[rb.anchor].moment += tree_.mass(rb.body) * (measured_tree_.com(rb.body) - measured_tree_.pos(a));
  }
  // The waist chain at its targets, the pelvis at the origin, unrotated: the moment is then
  // pelvis-frame.
  for (int k = 0; k < 3; ++k) qpos_[qadr_[waist_[k]]] = config_.waist_targets[k];
  tree_.set_root(Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity());
  upper_moment_.setZero();
  for (int b : waist_bodies_) {
    tree_.forward_body(b, qpos_.data());
    upper_moment_ += tree_.mass(b) * tree_.com(b);
  }
  for (const RigidAnchor& a : rigid_anchors_) {
    const Eigen::Matrix3d& R = measured_tree_.rot(a.body);
    upper_moment_ += a.mass * tree_.pos(a.body) + tree_.rot(a.body) * (R.transpose() * a.moment);
  }
}

void StanceSolver::set_legs(double z, const Vector& x) {
  // Pelvis pitch about the stance frame's y axis only: roll = yaw = 0.
  Eigen::Matrix3d R;
  const double c = std::cos(x[14]), s = std::sin(x[14]);
  R << c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c;
  const Eigen::Vector3d p(x[0], x[1], z);
  for (int k = 0; k < 12; ++k) qpos_[qadr_[leg_[k]]] = x[2 + k];
  tree_.set_root(p, R);
  Eigen::Vector3d moment = upper_mass_ * p + R * upper_moment_;
  for (int b : leg_body_) {
    tree_.forward_subtree(b, qpos_.data());
    tree_.subtree_com(b);
    moment += tree_.subtree_mass(b) * tree_.subtree_com_of(b);
  }
  com_ = moment / tree_.subtree_mass(root_body_);
}

void StanceSolver::reset(const double* q_motor, const std::array<double, 4>& quat) {
  ready_ = false;
  have_solution_ = false;
  if (q_motor == nullptr || !finite(q_motor, kJoints) || !finite(quat)) return;
  const double n2 = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3];
  if (!(n2 > 0.25)) return;
  load_measured(q_motor, quat, Measured::kKinematics);
  std::array<Eigen::Vector3d, 2> p;
  std::array<double, 2> yaw{};
  for (int k = 0; k < 2; ++k) {
    const Eigen::Matrix3d& R = measured_tree_.rot(foot_body_[k]);
    p[k] = measured_tree_.pos(foot_body_[k]) + R * sole_local_;
    yaw[k] = std::atan2(R(1, 0), R(0, 0));
  }
  // Stance frame: floor under the midpoint of the sole centres, x along the mean heading.
  const Eigen::Vector3d mid = 0.5 * (p[0] + p[1]);
  const double yaw_mid = std::atan2(std::sin(yaw[0]) + std::sin(yaw[1]), std::cos(yaw[0]) + std::cos(yaw[1]));
  const Eigen::Matrix3d Rm = rot_z(yaw_mid);
  for (int k = 0; k < 2; ++k) {
    foot_p_[k] = Rm.transpose() * (p[k] - mid);
    foot_p_[k][2] = 0.0;  // both soles flat on the floor
    foot_R_[k] = rot_z(yaw[k] - yaw_mid);
  }
  com_target_ = Eigen::Vector2d(config_.com_offset_x, 0.0);
  const Eigen::Vector3d pelvis = Rm.transpose() * (-mid);
  x_[0] = pelvis[0];
  x_[1] = pelvis[1];
  for (int k = 0; k < 12; ++k) x_[2 + k] = q_motor[leg_[k]];
  // Newton from straight knees finds the branch that bends them backwards, past their limit:
  // start from a bent knee, the branch the stance range lies on.
  for (int k : {3, 9}) x_[2 + k] = std::max(x_[2 + k], kKneeWarmStart);
  x_[14] = 0.0;
  lean_ = false;
  have_vcom_ = false;
  vcom_.setZero();
  z_ref_ = std::clamp(pelvis_height(q_motor, quat), config_.min_height, config_.max_height);
  ready_ = true;
}

void StanceSolver::stance_kinematics(double z, const Vector& x, const double* q_motor,
                                     std::array<Eigen::Vector3d, 2>* sole, std::array<Eigen::Matrix3d, 2>* rot,
                                     Eigen::Vector3d* com) {
  load_upper_body(q_motor, kUpright);
  set_legs(z, x);
  for (int k = 0; k < 2; ++k) {
    const Eigen::Matrix3d& R = tree_.rot(foot_body_[k]);
    (*rot)[k] = R;
    (*sole)[k] = tree_.pos(foot_body_[k]) + R * sole_local_;
  }
  *com = com_;
}

void StanceSolver::residual(double z, const Vector& x, const double* q_motor, bool lean, Vector* r, Matrix* J) {
  load_upper_body(q_motor, kUpright);
  evaluate(z, x, lean, r, J);
}

void StanceSolver::evaluate(double z, const Vector& x, bool lean, Vector* r, Matrix* J) {
  set_legs(z, x);
  for (int k = 0; k < 2; ++k) {
    const int b = foot_body_[k];
    const Eigen::Matrix3d& R = tree_.rot(b);
    const Eigen::Matrix3d E = R * foot_R_[k].transpose();
    r->segment<3>(6 * k) = tree_.pos(b) + R * sole_local_ - foot_p_[k];
    (*r)[6 * k + 3] = 0.5 * (E(2, 1) - E(1, 2));
    (*r)[6 * k + 4] = 0.5 * (E(0, 2) - E(2, 0));
    (*r)[6 * k + 5] = 0.5 * (E(1, 0) - E(0, 1));
  }
  for (int a = 0; a < 2; ++a) (*r)[12 + a] = com_[a] - com_target_[a];
  (*r)[14] = lean ? 0.5 * (x[2 + 4] + x[2 + 10]) - config_.ankle_pitch_min : x[14];
  if (J != nullptr) jacobian(lean, J);
}

void StanceSolver::jacobian(bool lean, Matrix* J) {
  const int nv = model_->nv;
  // Column c of J is the velocity DoF of unknown c: pelvis x, y (free joint, world frame),
  // the leg hinges, pelvis pitch (free joint angular y, body frame = stance y while roll and
  // yaw are zero).
  int col_dof[kUnknowns];
  col_dof[0] = root_dadr_;
  col_dof[1] = root_dadr_ + 1;
  for (int k = 0; k < 12; ++k) col_dof[2 + k] = dadr_[leg_[k]];
  col_dof[14] = root_dadr_ + 4;
  J->setZero();
  for (int k = 0; k < 2; ++k) {
    const int b = foot_body_[k];
    const Eigen::Matrix3d& R = tree_.rot(b);
    const Eigen::Vector3d p = tree_.pos(b) + R * sole_local_;
    tree_.jacobian(b, p, jacp_.data(), jacr_.data());
    const Eigen::Matrix3d E = R * foot_R_[k].transpose();
    // d/dt 0.5 vee(E - E^T) = 0.5 (tr(E) I - E) w for dE/dt = [w] E.
    const Eigen::Matrix3d D = 0.5 * (E.trace() * Eigen::Matrix3d::Identity() - E);
    for (int c = 0; c < kUnknowns; ++c) {
      const int dof = col_dof[c];
      const Eigen::Vector3d w(jacr_[dof], jacr_[nv + dof], jacr_[2 * nv + dof]);
      for (int a = 0; a < 3; ++a) (*J)(6 * k + a, c) = jacp_[a * nv + dof];
      J->block<3, 1>(6 * k + 3, c) = D * w;
    }
  }
  // CoM rows: the pelvis moves everything; a leg joint moves its subtree's share of the mass.
  const double total = tree_.subtree_mass(root_body_);
  const Eigen::Vector3d pitch_axis = tree_.rot(root_body_).col(1);
  const Eigen::Vector3d pitch = pitch_axis.cross(com_ - tree_.pos(root_body_));
  for (int a = 0; a < 2; ++a) {
    (*J)(12 + a, a) = 1.0;
    (*J)(12 + a, 14) = pitch[a];
  }
  for (int k = 0; k < 12; ++k) {
    const Eigen::Vector3d v = tree_.com_jacobian_column(leg_body_of_[k], total);
    (*J)(12, 2 + k) = v[0];
    (*J)(13, 2 + k) = v[1];
  }
  if (lean) {
    (*J)(14, 2 + 4) = (*J)(14, 2 + 10) = 0.5;
  } else {
    (*J)(14, 14) = 1.0;
  }
}

bool StanceSolver::can_reuse(const double* q_motor) const {
  if (!have_solution_ || config_.reuse_tolerance <= 0.0 || z_ref_ != z_solved_) return false;
  for (int i = 0; i < kJoints; ++i) {
    // Legs are the unknowns and the waist is set to its targets: only the arms are inputs.
    if (!is_arm_[i]) continue;
    if (std::abs(q_motor[i] - q_solved_[i]) > config_.reuse_tolerance) return false;
  }
  return true;
}

bool StanceSolver::structured_step(Vector* dx) {
  // The unknowns not in a leg: pelvis x, y, pitch. A foot's rows involve them and its own leg
  // only, so each leg's step follows from the pelvis step through its 6 x 6 block, and the
  // CoM and ankle/pitch rows leave a 3 x 3 system for the pelvis.
  constexpr int kPelvis[3] = {0, 1, 14};
  // Per leg, columns: -r_foot, then -(the foot rows' pelvis columns); solved: d_leg = a + M u.
  std::array<Eigen::Matrix<double, 6, 4>, 2> aM;
  for (int side = 0; side < 2; ++side) {
    Eigen::Matrix<double, 6, 6> B = J_.block<6, 6>(6 * side, 2 + 6 * side);
    aM[side].col(0) = -r_.segment<6>(6 * side);
    for (int c = 0; c < 3; ++c) aM[side].col(1 + c) = -J_.block<6, 1>(6 * side, kPelvis[c]);
    if (!gauss_solve(B, aM[side])) return false;
  }
  Eigen::Matrix3d S;
  Eigen::Matrix<double, 3, 1> u;
  for (int i = 0; i < 3; ++i) {
    const int row = 12 + i;
    double rhs = -r_[row];
    for (int k = 0; k < 6; ++k) rhs -= J_(row, 2 + k) * aM[0](k, 0) + J_(row, 8 + k) * aM[1](k, 0);
    u[i] = rhs;
    for (int c = 0; c < 3; ++c) {
      double v = J_(row, kPelvis[c]);
      for (int k = 0; k < 6; ++k) v += J_(row, 2 + k) * aM[0](k, 1 + c) + J_(row, 8 + k) * aM[1](k, 1 + c);
      S(i, c) = v;
    }
  }
  if (!gauss_solve(S, u)) return false;
  for (int c = 0; c < 3; ++c) (*dx)[kPelvis[c]] = u[c];
  for (int side = 0; side < 2; ++side) {
    for (int k = 0; k < 6; ++k) {
      (*dx)[2 + 6 * side + k] = aM[side](k, 0) + aM[side](k, 1) * u[0] + aM[side](k, 2) * u[1] + aM[side](k, 3) * u[2];
    }
  }
  return true;
}

bool StanceSolver::newton(double z, bool lean) {
  const StanceConfig& c = config_;
  double worst = std::numeric_limits<double>::infinity();
  for (int it = 0; it <= c.max_iters; ++it) {
    evaluate(z, x_, lean, &r_, nullptr);
    // allFinite: Eigen's maxCoeff leaves NaN's effect unspecified.
    worst = r_.allFinite() ? r_.cwiseAbs().maxCoeff() : std::numeric_limits<double>::quiet_NaN();
    if (!std::isfinite(worst) || worst < c.tolerance || it == c.max_iters) break;
    jacobian(lean, &J_);  // at the pose evaluate() set, only when a step follows
    Vector dx;
    // A near-singular leg block (a knee within ~1e-6 rad of straight, which the bent warm start
    // and the height range keep away from) or pelvis system: no step, the solve fails.
    if (!structured_step(&dx) || !dx.allFinite()) return false;
    const double biggest = dx.cwiseAbs().maxCoeff();
    if (biggest > c.max_step) dx *= c.max_step / biggest;
    x_ += dx;
    ++stats_.iterations;
  }
  stats_.residual = worst;
  return std::isfinite(worst) && worst < c.accept_tolerance;
}

void StanceSolver::measured_dynamics(const double* q_motor, const std::array<double, 4>& quat, const double* dq_motor,
                                     double* tau_gravity, Eigen::Matrix<double, 3, kJoints>* jcc,
                                     Eigen::Matrix<double, 6, 1>* v_base) {
  const int nv = model_->nv;
  load_measured(q_motor, quat, Measured::kGravity);
  // A foot's rows involve the base and its own leg's six joints only: the joint part is kept
  // as one 6 x 6 block per foot (columns in the leg's unknowns' order).
  for (int k = 0; k < 2; ++k) {
    const int b = foot_body_[k];
    const Eigen::Vector3d p = measured_tree_.pos(b) + measured_tree_.rot(b) * sole_local_;
    measured_tree_.jacobian(b, p, jacp_.data(), jacr_.data());
    for (int a = 0; a < 3; ++a) {
      for (int c = 0; c < 6; ++c) {
        jf_b_(6 * k + a, c) = jacp_[a * nv + root_dadr_ + c];
        jf_b_(6 * k + 3 + a, c) = jacr_[a * nv + root_dadr_ + c];
      }
      for (int m = 0; m < 6; ++m) {
        const int dof = dadr_[leg_[6 * k + m]];
        jf_leg_[k](a, m) = jacp_[a * nv + dof];
        jf_leg_[k](3 + a, m) = jacr_[a * nv + dof];
      }
    }
  }
  measured_tree_.com_jacobian(jcom_.data());
  for (int a = 0; a < 3; ++a) {
    for (int c = 0; c < 6; ++c) jc_b_(a, c) = jcom_[a * nv + root_dadr_ + c];
  }
  llt_.compute(jf_b_.transpose().lazyProduct(jf_b_));
  // Base rows of the static balance g = S^T tau + J_f^T f: the least-norm foot wrenches
  // that carry the robot's weight; the joint rows give the torques.
  Eigen::Matrix<double, 6, 1> g_b;
  for (int c = 0; c < 6; ++c) g_b[c] = qfrc_[root_dadr_ + c];
  const Eigen::Matrix<double, 12, 1> f = jf_b_ * llt_.solve(g_b);
  for (int i = 0; i < kJoints; ++i) tau_gravity[i] = qfrc_[dadr_[i]];
  for (int k = 0; k < 2; ++k) {
    const Eigen::Matrix<double, 6, 1> tau_f = jf_leg_[k].transpose() * f.segment<6>(6 * k);
    for (int m = 0; m < 6; ++m) tau_gravity[leg_[6 * k + m]] -= tau_f[m];
  }
  // Feet fixed: J_f,b v_b + J_f,j dq = 0 (least squares) -> v_b = -(J_f,b^T J_f,b)^-1 J_f,b^T J_f,j dq,
  // and J_cc = J_c,j - J_c,b (J_f,b^T J_f,b)^-1 J_f,b^T J_f,j, its 3 x 12 left factor formed first
  // (only the leg columns change).
  if (jcc != nullptr) {
    for (int a = 0; a < 3; ++a) {
      for (int i = 0; i < kJoints; ++i) (*jcc)(a, i) = jcom_[a * nv + dadr_[i]];
    }
    const Eigen::Matrix<double, 12, 3> w = jf_b_.lazyProduct(llt_.solve(jc_b_.transpose()));
    for (int k = 0; k < 2; ++k) {
      const Eigen::Matrix<double, 3, 6> d = w.middleRows<6>(6 * k).transpose().lazyProduct(jf_leg_[k]);
      for (int m = 0; m < 6; ++m) jcc->col(leg_[6 * k + m]) -= d.col(m);
    }
  }
  if (v_base != nullptr && dq_motor != nullptr) {
    Eigen::Matrix<double, 12, 1> foot_motion;
    for (int k = 0; k < 2; ++k) {
      Eigen::Matrix<double, 6, 1> dq_leg;
      for (int m = 0; m < 6; ++m) dq_leg[m] = dq_motor[leg_[6 * k + m]];
      foot_motion.segment<6>(6 * k) = jf_leg_[k] * dq_leg;
    }
    v_base->noalias() = -llt_.solve(jf_b_.transpose() * foot_motion);
  }
}

bool StanceSolver::solve(double z, const double* q_motor, const double* dq_motor, const std::array<double, 4>& quat,
                         const std::array<double, 3>& gyro, double* targets, double* kp, double* kd, double* tau_ff) {
  const StanceConfig& c = config_;
  ++stats_.calls;
  // The balance uses the feet-fixed kinematics only; the gyro is checked, not used.
  if (!ready_ || q_motor == nullptr || dq_motor == nullptr || !std::isfinite(z) || !finite(q_motor, kJoints) ||
      !finite(dq_motor, kJoints) || !finite(quat) || !finite(gyro) ||
      !(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3] > 0.25)) {
    ++stats_.failures;
    return false;
  }
  const double z_prev = z_ref_;
  const double step = c.height_rate * c.policy_dt;
  z_ref_ += std::clamp(std::clamp(z, c.min_height, c.max_height) - z_ref_, -step, step);
  if (can_reuse(q_motor)) {
    ++stats_.reused;
  } else {
    x_prev_ = x_;
    const bool lean_prev = lean_;
    load_upper_body(q_motor, quat);  // once for both active sets
    bool ok = newton(z_ref_, lean_);
    // Active set on the ankle: lean once the upright ankles would pass the limit, back upright
    // once the lean solution would pitch the pelvis backwards.
    const double ankle = 0.5 * (x_[2 + 4] + x_[2 + 10]);
    if (ok && ((!lean_ && ankle < c.ankle_pitch_min) || (lean_ && x_[14] < 0.0))) {
      lean_ = !lean_;
      ok = newton(z_ref_, lean_);
    }
    for (int k = 0; ok && k < 12; ++k) ok = x_[2 + k] >= leg_lo_[k] && x_[2 + k] <= leg_hi_[k];
    if (!ok) {
      x_ = x_prev_;
      lean_ = lean_prev;
      z_ref_ = z_prev;
      have_solution_ = false;
      ++stats_.failures;
      return false;
    }
    have_solution_ = true;
    z_solved_ = z_ref_;
    std::copy(q_motor, q_motor + kJoints, q_solved_.begin());
  }
  stats_.lean = lean_;

  tau_g_.fill(0.0);
  if (c.gravity_feedforward || c.com_damping > 0.0) {
    measured_dynamics(q_motor, quat, dq_motor, tau_g_.data(), &jcc_, nullptr);
    if (!c.gravity_feedforward) tau_g_.fill(0.0);
  }
  if (c.com_damping > 0.0) {
    const Eigen::Map<const Eigen::Matrix<double, kJoints, 1>> dq(dq_motor);
    const Eigen::Vector2d v = jcc_.topRows<2>() * dq;
    const double alpha = c.com_velocity_tau > 0.0 ? c.policy_dt / (c.com_velocity_tau + c.policy_dt) : 1.0;
    vcom_ = have_vcom_ ? Eigen::Vector2d(vcom_ + alpha * (v - vcom_)) : v;
    have_vcom_ = true;
    // Virtual force on the CoM through the two ankle pitch joints (each carries half).
    const double force = -c.com_damping * vcom_[0];
    tau_g_[leg_[4]] += 0.5 * jcc_(0, leg_[4]) * force;
    tau_g_[leg_[10]] += 0.5 * jcc_(0, leg_[10]) * force;
  }
  for (int i = 0; i < kJoints; ++i) {
    if (!std::isfinite(tau_g_[i])) {
      ++stats_.failures;
      return false;
    }
  }
  for (int k = 0; k < 12; ++k) targets[leg_[k]] = x_[2 + k];
  for (int k = 0; k < 3; ++k) targets[waist_[k]] = c.waist_targets[k];
  for (int i = 0; i < kJoints; ++i) {
    kp[i] = kp_[i];
    kd[i] = kd_[i];
    tau_ff[i] = is_arm_[i] && !c.arm_gravity_feedforward ? 0.0 : tau_g_[i];
  }
  return true;
}

double StanceSolver::pelvis_height(const double* q_motor, const std::array<double, 4>& quat) {
  if (q_motor == nullptr || !finite(q_motor, kJoints) || !finite(quat) ||
      !(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3] > 0.25)) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  load_measured(q_motor, quat, Measured::kKinematics);
  double lowest = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 2; ++k) {
    const Eigen::Matrix3d& R = measured_tree_.rot(foot_body_[k]);
    const double z0 = measured_tree_.pos(foot_body_[k])[2];
    for (int c = 0; c < 4; ++c) lowest = std::min(lowest, z0 + R.row(2).dot(corners_local_.row(c)));
  }
  return -lowest;  // the pelvis origin is at height 0 here
}

bool StanceSolver::measured_gravity(const double* q_motor, const std::array<double, 4>& quat, double* tau_motor) {
  if (q_motor == nullptr || tau_motor == nullptr || !finite(q_motor, kJoints) || !finite(quat) ||
      !(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3] > 0.25)) {
    return false;
  }
  load_measured(q_motor, quat, Measured::kGravity);
  for (int i = 0; i < kJoints; ++i) tau_motor[i] = qfrc_[dadr_[i]];
  return true;
}

}  // namespace handoff
