#include "kinematics/rigid_tree.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "common/robot_config.hpp"  // ConfigError

namespace handoff {

Eigen::Matrix3d quat_to_rotation(const double* wxyz) {
  double q[4] = {wxyz[0], wxyz[1], wxyz[2], wxyz[3]};
  mju_normalize4(q);
  double m[9];
  mju_quat2Mat(m, q);
  Eigen::Matrix3d R;
  R << m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8];
  return R;
}

namespace {

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& u) {
  Eigen::Matrix3d K;
  K << 0.0, -u[2], u[1], u[2], 0.0, -u[0], -u[1], u[0], 0.0;
  return K;
}

}  // namespace

RigidTree::RigidTree(const mjModel* m) {
  if (m == nullptr) throw ConfigError("rigid tree: no model");
  if (m->njnt == 0 || m->jnt_type[0] != mjJNT_FREE) throw ConfigError("rigid tree: joint 0 is not a free joint");
  root_ = m->jnt_bodyid[0];
  root_dof_ = m->jnt_dofadr[0];
  nv_ = m->nv;
  gravity_ = Eigen::Vector3d(m->opt.gravity[0], m->opt.gravity[1], m->opt.gravity[2]);
  const int n = m->nbody;
  parent_.assign(n, -1);
  end_.assign(n, 0);
  dof_.assign(n, -1);
  qadr_.assign(n, -1);
  mass_.assign(n, 0.0);
  subtree_mass_.assign(n, 0.0);
  q0_.assign(n, 0.0);
  body_pos_.assign(n, Eigen::Vector3d::Zero());
  body_ipos_.assign(n, Eigen::Vector3d::Zero());
  jnt_pos_.assign(n, Eigen::Vector3d::Zero());
  body_rot_.assign(n, Eigen::Matrix3d::Identity());
  rot_p_.assign(n, Eigen::Matrix3d::Zero());
  rot_c_.assign(n, Eigen::Matrix3d::Zero());
  rot_s_.assign(n, Eigen::Matrix3d::Zero());
  axis_local_.assign(n, Eigen::Vector3d::Zero());
  anchor_local_.assign(n, Eigen::Vector3d::Zero());
  offset_.assign(n, 0);
  xpos_.assign(n, Eigen::Vector3d::Zero());
  xipos_.assign(n, Eigen::Vector3d::Zero());
  anchor_.assign(n, Eigen::Vector3d::Zero());
  axis_.assign(n, Eigen::Vector3d::Zero());
  com_sub_.assign(n, Eigen::Vector3d::Zero());
  xmat_.assign(n, Eigen::Matrix3d::Identity());

  auto in_tree = [&](int b) {
    while (b > root_) b = m->body_parentid[b];
    return b == root_;
  };
  for (int b = root_; b < n; ++b) {
    if (!in_tree(b)) continue;
    const std::string name = mj_id2name(m, mjOBJ_BODY, b) ? mj_id2name(m, mjOBJ_BODY, b) : std::to_string(b);
    if (m->body_gravcomp[b] != 0.0) throw ConfigError("rigid tree: body '" + name + "' compensates gravity");
    parent_[b] = m->body_parentid[b];
    mass_[b] = m->body_mass[b];
    subtree_mass_[b] = m->body_subtreemass[b];
    body_pos_[b] = Eigen::Vector3d(m->body_pos + 3 * b);
    body_rot_[b] = quat_to_rotation(m->body_quat + 4 * b);
    body_ipos_[b] = Eigen::Vector3d(m->body_ipos + 3 * b);
    end_[b] = b + 1;
    if (b == root_) continue;
    if (m->body_jntnum[b] > 1) throw ConfigError("rigid tree: body '" + name + "' has more than one joint");
    if (m->body_jntnum[b] == 1) {
      const int j = m->body_jntadr[b];
      if (m->jnt_type[j] != mjJNT_HINGE) throw ConfigError("rigid tree: body '" + name + "' has a joint that is not a hinge");
      dof_[b] = m->jnt_dofadr[j];
      qadr_[b] = m->jnt_qposadr[j];
      q0_[b] = m->qpos0[qadr_[b]];
      jnt_pos_[b] = Eigen::Vector3d(m->jnt_pos + 3 * j);
      const Eigen::Vector3d a = Eigen::Vector3d(m->jnt_axis + 3 * j).normalized();
      const Eigen::Matrix3d& B = body_rot_[b];
      rot_p_[b] = B * a * a.transpose();
      rot_c_[b] = B - rot_p_[b];
      rot_s_[b] = B * cross_matrix(a);
      axis_local_[b] = B * a;
      anchor_local_[b] = B * jnt_pos_[b];
      offset_[b] = jnt_pos_[b].squaredNorm() > 0.0;
    }
  }
  // Subtree ranges: MuJoCo lists each subtree contiguously after its root.
  for (int b = n - 1; b > root_; --b) {
    if (parent_[b] < 0) continue;
    end_[parent_[b]] = std::max(end_[parent_[b]], end_[b]);
  }
  for (int b = root_; b < end_[root_]; ++b) {
    if (parent_[b] < 0) throw ConfigError("rigid tree: the robot's bodies are not contiguous in the model");
  }
}

void RigidTree::forward_body(int b, const double* qpos) {
  const int p = parent_[b];
  const Eigen::Matrix3d& Rp = xmat_[p];
  Eigen::Vector3d x = xpos_[p] + Rp * body_pos_[b];
  if (dof_[b] >= 0) {
    const double angle = qpos[qadr_[b]] - q0_[b];
    const double c = std::cos(angle), s = std::sin(angle);
    const Eigen::Matrix3d local = rot_p_[b] + c * rot_c_[b] + s * rot_s_[b];
    xmat_[b].noalias() = Rp * local;
    axis_[b].noalias() = Rp * axis_local_[b];
    if (offset_[b]) {
      anchor_[b] = x + Rp * anchor_local_[b];
      x = anchor_[b] - xmat_[b] * jnt_pos_[b];
    } else {
      anchor_[b] = x;
    }
  } else {
    xmat_[b].noalias() = Rp * body_rot_[b];
  }
  xpos_[b] = x;
  xipos_[b] = x + xmat_[b] * body_ipos_[b];
}

void RigidTree::set_root(const Eigen::Vector3d& p, const Eigen::Matrix3d& R) {
  xpos_[root_] = p;
  xmat_[root_] = R;
  xipos_[root_] = p + R * body_ipos_[root_];
}

void RigidTree::forward(const Eigen::Vector3d& p, const Eigen::Matrix3d& R, const double* qpos) {
  set_root(p, R);
  for (int b = root_ + 1; b < end_[root_]; ++b) forward_body(b, qpos);
}

void RigidTree::forward_subtree(int b, const double* qpos) {
  for (int k = b; k < end_[b]; ++k) forward_body(k, qpos);
}

void RigidTree::subtree_com(int b) {
  // Children after parents: accumulate mass moments backwards, then divide.
  for (int k = end_[b] - 1; k >= b; --k) com_sub_[k] = mass_[k] * xipos_[k];
  for (int k = end_[b] - 1; k > b; --k) com_sub_[parent_[k]] += com_sub_[k];
  for (int k = b; k < end_[b]; ++k) {
    com_sub_[k] = subtree_mass_[k] > 0.0 ? Eigen::Vector3d(com_sub_[k] / subtree_mass_[k]) : xipos_[k];
  }
}

void RigidTree::jacobian(int b, const Eigen::Vector3d& point, double* jacp, double* jacr) const {
  if (jacp != nullptr) std::fill(jacp, jacp + 3 * nv_, 0.0);
  if (jacr != nullptr) std::fill(jacr, jacr + 3 * nv_, 0.0);
  for (int k = b; k != root_; k = parent_[k]) {
    const int d = dof_[k];
    if (d < 0) continue;
    const Eigen::Vector3d v = axis_[k].cross(point - anchor_[k]);
    for (int a = 0; a < 3; ++a) {
      if (jacp != nullptr) jacp[a * nv_ + d] = v[a];
      if (jacr != nullptr) jacr[a * nv_ + d] = axis_[k][a];
    }
  }
  const Eigen::Vector3d r = point - xpos_[root_];
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d w = xmat_[root_].col(c);
    const Eigen::Vector3d v = w.cross(r);
    for (int a = 0; a < 3; ++a) {
      if (jacp != nullptr) {
        jacp[a * nv_ + root_dof_ + c] = a == c ? 1.0 : 0.0;
        jacp[a * nv_ + root_dof_ + 3 + c] = v[a];
      }
      if (jacr != nullptr) jacr[a * nv_ + root_dof_ + 3 + c] = w[a];
    }
  }
}

void RigidTree::com_jacobian(double* jacp) const {
  std::fill(jacp, jacp + 3 * nv_, 0.0);
  const double total = subtree_mass_[root_];
  for (int k = root_ + 1; k < end_[root_]; ++k) {
    if (dof_[k] < 0) continue;
    const Eigen::Vector3d v = com_jacobian_column(k, total);
    for (int a = 0; a < 3; ++a) jacp[a * nv_ + dof_[k]] = v[a];
  }
  const Eigen::Vector3d r = com_sub_[root_] - xpos_[root_];
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d v = xmat_[root_].col(c).cross(r);
    for (int a = 0; a < 3; ++a) {
      jacp[a * nv_ + root_dof_ + c] = a == c ? 1.0 : 0.0;
      jacp[a * nv_ + root_dof_ + 3 + c] = v[a];
    }
  }
}

void RigidTree::gravity_bias(double* qfrc) const {
  // The bias is minus gravity's generalized force: -J_com,sub^T (m_sub g) per DoF.
  for (int k = root_ + 1; k < end_[root_]; ++k) {
    if (dof_[k] < 0) continue;
    qfrc[dof_[k]] = -axis_[k].cross(com_sub_[k] - anchor_[k]).dot(subtree_mass_[k] * gravity_);
  }
  const Eigen::Vector3d weight = subtree_mass_[root_] * gravity_;
  const Eigen::Vector3d r = com_sub_[root_] - xpos_[root_];
  for (int c = 0; c < 3; ++c) {
    qfrc[root_dof_ + c] = -weight[c];
    qfrc[root_dof_ + 3 + c] = -xmat_[root_].col(c).cross(r).dot(weight);
  }
}

}  // namespace handoff
