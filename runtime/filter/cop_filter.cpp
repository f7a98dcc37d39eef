#include "filter/cop_filter.hpp"

#include "common/robot_model.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace handoff {

CopFilter::~CopFilter() {
  if (data_) mj_deleteData(data_);
  if (model_) mj_deleteModel(model_);
}


void CopFilter::configure(const std::string& mjcf_path, const std::vector<std::string>& joint_names,
                          const CopFilterConfig& config, const std::vector<double>& lower,
                          const std::vector<double>& upper, const std::vector<PayloadMass>& payload) {
  if (joint_names.size() != kJoints) {
    throw std::invalid_argument("CopFilter: expected 29 joint names, got " + std::to_string(joint_names.size()));
  }
  mjModel* m = load_robot_model(mjcf_path, payload);
  if (data_) mj_deleteData(data_);
  if (model_) mj_deleteModel(model_);
  model_ = m;
  data_ = mj_makeData(m);
  cfg_ = config;
  if (m->njnt < 1 || m->jnt_type[0] != mjJNT_FREE) throw std::runtime_error("CopFilter: " + mjcf_path + " has no free joint");
  root_body_ = m->jnt_bodyid[0];
  for (int i = 0; i < kJoints; ++i) {
    const int j = mj_name2id(m, mjOBJ_JOINT, joint_names[i].c_str());
    if (j < 0) throw std::runtime_error("CopFilter: joint " + joint_names[i] + " not in " + mjcf_path);
    qadr_[i] = m->jnt_qposadr[j];
    dadr_[i] = m->jnt_dofadr[j];
  }
  for (int k = 0; k < kSub; ++k) {
    auto it = std::find(joint_names.begin(), joint_names.end(), kSubspaceJoints[k]);
    if (it == joint_names.end()) throw std::runtime_error(std::string("CopFilter: no joint ") + kSubspaceJoints[k]);
    sub_[k] = static_cast<int>(it - joint_names.begin());
  }
  const char* feet[2] = {"left_ankle_roll_link", "right_ankle_roll_link"};
  for (int k = 0; k < 2; ++k) {
    foot_body_[k] = mj_name2id(m, mjOBJ_BODY, feet[k]);
    if (foot_body_[k] < 0) throw std::runtime_error(std::string("CopFilter: no body ") + feet[k]);
  }
  // Sole rectangle from the left foot's capsules (segment end points, bottom = z - radius).
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e9), hi = Eigen::Vector3d::Constant(-1e9);
  double radius = 0.0;
  for (int g = 0; g < m->ngeom; ++g) {
    if (m->geom_bodyid[g] != foot_body_[0] || m->geom_type[g] != mjGEOM_CAPSULE) continue;
    double r[9];
    mju_quat2Mat(r, m->geom_quat + 4 * g);
    for (int s = -1; s <= 1; s += 2) {
      for (int a = 0; a < 3; ++a) {
        const double p = m->geom_pos[3 * g + a] + s * r[3 * a + 2] * m->geom_size[3 * g + 1];
        lo[a] = std::min(lo[a], p);
        hi[a] = std::max(hi[a], p);
      }
    }
    radius = m->geom_size[3 * g];
  }
  if (radius <= 0.0) throw std::runtime_error("CopFilter: no foot capsules in " + mjcf_path);
  const double z = lo[2] - radius;
  corners_local_ << lo[0], lo[1], z, hi[0], lo[1], z, hi[0], hi[1], z, lo[0], hi[1], z;
  lower_ = lower;
  upper_ = upper;
  if (!lower_.empty() && (lower_.size() != kJoints || upper_.size() != kJoints)) {
    throw std::invalid_argument("CopFilter: limits need 29 values each");
  }
  jacp_.assign(3 * m->nv, 0.0);
  jacr_.assign(3 * m->nv, 0.0);
  jcom_.assign(3 * m->nv, 0.0);
  // Neutral pose so evaluate() on a fresh filter is well defined.
  mj_resetData(m, data_);
}

void CopFilter::evaluate(const double* q, const std::array<double, 4>& quat) {
  const mjModel* m = model_;
  mjData* d = data_;
  d->qpos[0] = d->qpos[1] = d->qpos[2] = 0.0;
  const double n = std::sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  for (int a = 0; a < 4; ++a) d->qpos[3 + a] = quat[a] / n;
  for (int i = 0; i < kJoints; ++i) d->qpos[qadr_[i]] = q[i];
  mj_kinematics(m, d);
  mj_comPos(m, d);
  for (int a = 0; a < 3; ++a) com_[a] = d->subtree_com[3 * root_body_ + a];

  mj_jacSubtreeCom(m, d, jcom_.data(), root_body_);
  const int nv = m->nv;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 6; ++c) jc_b_(r, c) = jcom_[r * nv + c];
    for (int i = 0; i < kJoints; ++i) jc_j_(r, i) = jcom_[r * nv + dadr_[i]];
  }
  sole_z_ = 1e9;
  Eigen::Vector2d heading = Eigen::Vector2d::Zero(), mid = Eigen::Vector2d::Zero();
  double foot_z[2];
  for (int k = 0; k < 2; ++k) {
    const int b = foot_body_[k];
    mj_jac(m, d, jacp_.data(), jacr_.data(), d->xpos + 3 * b, b);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 6; ++c) {
        jf_b_(6 * k + r, c) = jacp_[r * nv + c];
        jf_b_(6 * k + 3 + r, c) = jacr_[r * nv + c];
      }
      for (int i = 0; i < kJoints; ++i) {
        jf_j_(6 * k + r, i) = jacp_[r * nv + dadr_[i]];
        jf_j_(6 * k + 3 + r, i) = jacr_[r * nv + dadr_[i]];
      }
    }
    Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> R(d->xmat + 9 * b);
    Eigen::Map<const Eigen::Vector3d> p(d->xpos + 3 * b);
    for (int c = 0; c < 4; ++c) {
      corners_w_.row(4 * k + c) = (R * corners_local_.row(c).transpose() + p).transpose();
      sole_z_ = std::min(sole_z_, corners_w_(4 * k + c, 2));
    }
    heading += R.col(0).head<2>();
    mid += p.head<2>();
    foot_z[k] = p[2];
    tilt_[k] = std::acos(std::clamp(R(2, 2), -1.0, 1.0));
  }
  foot_dz_ = std::abs(foot_z[0] - foot_z[1]);
  // Base eliminated by least squares: v_b = -(Jb^T Jb)^-1 Jb^T Jj qdot.
  llt_.compute(jf_b_.transpose() * jf_b_);
  base_map_.noalias() = jf_b_.transpose() * jf_j_;
  llt_.solveInPlace(base_map_);
  jcc_ = jc_j_;
  jcc_.noalias() -= jc_b_ * base_map_;

  // Box in the mid-feet heading frame (yaw of the summed feet x-axes).
  mid *= 0.5;
  const double yaw = std::atan2(heading[1], heading[0]);
  const double c = std::cos(yaw), s = std::sin(yaw);
  Eigen::Matrix2d Rz;
  Rz << c, -s, s, c;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(1e9), hi = Eigen::Vector2d::Constant(-1e9);
  for (int r = 0; r < 8; ++r) {
    const Eigen::Vector2d l = Rz.transpose() * (corners_w_.row(r).head<2>().transpose() - mid);
    lo = lo.cwiseMin(l);
    hi = hi.cwiseMax(l);
  }
  lo.array() += cfg_.delta;
  hi.array() -= cfg_.delta;
  const Eigen::Vector2d xi = Rz.transpose() * (com_.head<2>() - mid);
  const double dist[4] = {xi[0] - lo[0], hi[0] - xi[0], xi[1] - lo[1], hi[1] - xi[1]};
  static constexpr double kNormals[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  int k = 0;
  for (int i = 1; i < 4; ++i) {
    if (dist[i] < dist[k]) k = i;
  }
  h_ = dist[k];
  grad_ = Rz * Eigen::Vector2d(kNormals[k][0], kNormals[k][1]);
}

const CopFilterResult& CopFilter::apply(const double* q_meas, const double* dq_meas,
                                        const std::array<double, 4>& quat, const std::array<double, 3>& gyro,
                                        double* q_target) {
  result_ = CopFilterResult{};
  if (!cfg_.enabled || !model_) return result_;
  evaluate(q_meas, quat);
  result_.h = h_;
  const double dt = cfg_.control_dt;
  const double z_com = std::max(com_[2] - sole_z_, 0.05);
  result_.lookahead = dt + 1.0 / std::sqrt(cfg_.gravity / z_com);
  Eigen::Map<const Eigen::Matrix<double, kJoints, 1>> dq(dq_meas), qm(q_meas);
  Eigen::Map<Eigen::Matrix<double, kJoints, 1>> qt(q_target);
  const Eigen::Matrix<double, 1, kJoints> g_row = grad_.transpose() * jcc_.topRows<2>();  // dh/dq under contact
  const double qdot_h = g_row * ((qt - qm) / dt);
  result_.h_pred_raw = result_.h_pred = h_ + result_.lookahead * qdot_h;

  const double gyro_n = std::sqrt(gyro[0] * gyro[0] + gyro[1] * gyro[1] + gyro[2] * gyro[2]);
  const double com_speed = (jcc_.topRows<2>() * dq).norm();
  if (tilt_[0] > cfg_.max_foot_tilt || tilt_[1] > cfg_.max_foot_tilt || foot_dz_ > cfg_.max_foot_dz) {
    result_.gate = CopGate::kFeetNotLevel;
    return result_;
  }
  if (gyro_n > cfg_.max_gyro || com_speed > cfg_.max_com_speed) {
    result_.gate = CopGate::kMoving;
    return result_;
  }
  if (z_com > cfg_.max_com_height) {
    result_.gate = CopGate::kTooHigh;
    return result_;
  }
  result_.gate = CopGate::kActive;
  if (result_.h_pred_raw >= cfg_.h_tgt) return result_;

  double a[kSub], aa = 0.0;
  for (int k = 0; k < kSub; ++k) {
    a[k] = g_row[sub_[k]];
    aa += a[k] * a[k];
  }
  if (aa < 1e-12) return result_;
  const double T = result_.lookahead;
  const double scale = (cfg_.h_tgt - result_.h_pred_raw) / (T * aa);  // u = scale * a (rad/s)
  double gain = 0.0;
  for (int k = 0; k < kSub; ++k) {
    const int i = sub_[k];
    double step = std::clamp(dt * scale * a[k], -cfg_.max_correction, cfg_.max_correction);
    double target = q_target[i] + step;
    if (!lower_.empty()) target = std::clamp(target, lower_[i], upper_[i]);
    step = target - q_target[i];
    if (step * a[k] < 0.0) step = 0.0;  // a limit clamp must not push the wrong way
    q_target[i] += step;
    gain += a[k] * step / dt;
  }
  result_.h_pred = result_.h_pred_raw + T * gain;
  result_.corrected = true;
  return result_;
}

}  // namespace handoff
