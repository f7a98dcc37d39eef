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

RigidTree::RigidTree(const mjModel* m) : model_(m) {
  if (m == nullptr) throw ConfigError("rigid tree: no model");
  if (m->njnt == 0 || m->jnt_type[0] != mjJNT_FREE) throw ConfigError("rigid tree: joint 0 is not a free joint");
  root_ = m->jnt_bodyid[0];
  root_dof_ = m->jnt_dofadr[0];
  nv_ = m->nv;
  gravity_ = Eigen::Vector3d(m->opt.gravity[0], m->opt.gravity[1], m->opt.gravity[2]);
  const int n = m->nbody;
  auto bodies = std::make_shared<std::vector<Body>>(n);
  std::vector<Body>& B = *bodies;
  pose_.assign(n, Pose{});

  auto in_tree = [&](int b) {
    while (b > root_) b = m->body_parentid[b];
    return b == root_;
  };
  for (int b = root_; b < n; ++b) {
    if (!in_tree(b)) continue;
    const std::string name = mj_id2name(m, mjOBJ_BODY, b) ? mj_id2name(m, mjOBJ_BODY, b) : std::to_string(b);
    if (m->body_gravcomp[b] != 0.0) throw ConfigError("rigid tree: body '" + name + "' compensates gravity");
    Body& k = B[b];
    k.parent = m->body_parentid[b];
    k.mass = m->body_mass[b];
    k.subtree_mass = m->body_subtreemass[b];
    k.pos = Eigen::Vector3d(m->body_pos + 3 * b);
    k.rot = quat_to_rotation(m->body_quat + 4 * b);
    k.ipos = Eigen::Vector3d(m->body_ipos + 3 * b);
    k.end = b + 1;
    if (b == root_) continue;
    if (m->body_jntnum[b] > 1) throw ConfigError("rigid tree: body '" + name + "' has more than one joint");
    if (m->body_jntnum[b] == 1) {
      const int j = m->body_jntadr[b];
      if (m->jnt_type[j] != mjJNT_HINGE) throw ConfigError("rigid tree: body '" + name + "' has a joint that is not a hinge");
      k.dof = m->jnt_dofadr[j];
      k.qadr = m->jnt_qposadr[j];
      k.q0 = m->qpos0[k.qadr];
      k.jnt_pos = Eigen::Vector3d(m->jnt_pos + 3 * j);
      const Eigen::Vector3d a = Eigen::Vector3d(m->jnt_axis + 3 * j).normalized();
      const Eigen::Matrix3d& R = k.rot;
      k.rot_p = R * a * a.transpose();
      k.rot_c = R - k.rot_p;
      k.rot_s = R * cross_matrix(a);
      k.axis_local = R * a;
      k.anchor_local = R * k.jnt_pos;
      k.offset = k.jnt_pos.squaredNorm() > 0.0;
      // Exact comparisons: the fast pose below must give the general one's numbers bit for bit
      // (its products with the exact 0 and 1 entries of P, C and S drop out).
      if (R == Eigen::Matrix3d::Identity()) {
        for (int i = 0; i < 3; ++i) {
          if (std::abs(a[i]) == 1.0 && a[(i + 1) % 3] == 0.0 && a[(i + 2) % 3] == 0.0) {
            k.coordinate_axis = i;
            k.axis_sign = a[i];
          }
        }
      }
    }
  }
  // Subtree ranges: MuJoCo lists each subtree contiguously after its root.
  for (int b = n - 1; b > root_; --b) {
    if (B[b].parent < 0) continue;
    B[B[b].parent].end = std::max(B[B[b].parent].end, B[b].end);
  }
  for (int b = root_; b < B[root_].end; ++b) {
    if (B[b].parent < 0) throw ConfigError("rigid tree: the robot's bodies are not contiguous in the model");
  }
  bodies_ = std::move(bodies);
}

void RigidTree::forward_body(int b, const double* qpos) {
  const Body& k = body(b);
  const Pose& parent = pose_[k.parent];
  Pose& pose = pose_[b];
  const Eigen::Matrix3d& Rp = parent.xmat;
  Eigen::Vector3d x = parent.xpos + Rp * k.pos;
  if (k.dof >= 0) {
    const double angle = qpos[k.qadr] - k.q0;
    const double c = std::cos(angle), s = k.axis_sign * std::sin(angle);
    if (k.coordinate_axis >= 0) {
      // Rp Rot(e_i, q): column i is the parent's, the other two turn in their plane.
      const int i = k.coordinate_axis, j = (i + 1) % 3, l = (i + 2) % 3;
      pose.xmat.col(i) = Rp.col(i);
      pose.xmat.col(j) = c * Rp.col(j) + s * Rp.col(l);
      pose.xmat.col(l) = c * Rp.col(l) - s * Rp.col(j);
      pose.axis = k.axis_sign * Rp.col(i);
    } else {
      const Eigen::Matrix3d local = k.rot_p + c * k.rot_c + s * k.rot_s;
      pose.xmat.noalias() = Rp * local;
      pose.axis.noalias() = Rp * k.axis_local;
    }
    if (k.offset) {
      pose.anchor = x + Rp * k.anchor_local;
      x = pose.anchor - pose.xmat * k.jnt_pos;
    } else {
      pose.anchor = x;
    }
  } else {
    pose.xmat.noalias() = Rp * k.rot;
  }
  pose.xpos = x;
  pose.xipos = x + pose.xmat * k.ipos;
}

void RigidTree::set_root(const Eigen::Vector3d& p, const Eigen::Matrix3d& R) {
  Pose& pose = pose_[root_];
  pose.xpos = p;
  pose.xmat = R;
  pose.xipos = p + R * body(root_).ipos;
}

void RigidTree::forward(const Eigen::Vector3d& p, const Eigen::Matrix3d& R, const double* qpos) {
  set_root(p, R);
  for (int b = root_ + 1; b < body(root_).end; ++b) forward_body(b, qpos);
}

void RigidTree::forward_subtree(int b, const double* qpos) {
  for (int k = b; k < body(b).end; ++k) forward_body(k, qpos);
}

void RigidTree::subtree_com(int b) {
  // Children after parents: accumulate mass moments backwards, then divide.
  const int end = body(b).end;
  for (int k = end - 1; k >= b; --k) pose_[k].com_sub = body(k).mass * pose_[k].xipos;
  for (int k = end - 1; k > b; --k) pose_[body(k).parent].com_sub += pose_[k].com_sub;
  for (int k = b; k < end; ++k) {
    const double m = body(k).subtree_mass;
    pose_[k].com_sub = m > 0.0 ? Eigen::Vector3d(pose_[k].com_sub / m) : pose_[k].xipos;
  }
}

void RigidTree::jacobian(int b, const Eigen::Vector3d& point, double* jacp, double* jacr) const {
  if (jacp != nullptr) std::fill(jacp, jacp + 3 * nv_, 0.0);
  if (jacr != nullptr) std::fill(jacr, jacr + 3 * nv_, 0.0);
  for (int k = b; k != root_; k = body(k).parent) {
    const int d = body(k).dof;
    if (d < 0) continue;
    const Pose& p = pose_[k];
    const Eigen::Vector3d v = p.axis.cross(point - p.anchor);
    for (int a = 0; a < 3; ++a) {
      if (jacp != nullptr) jacp[a * nv_ + d] = v[a];
      if (jacr != nullptr) jacr[a * nv_ + d] = p.axis[a];
    }
  }
  const Pose& root = pose_[root_];
  const Eigen::Vector3d r = point - root.xpos;
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d w = root.xmat.col(c);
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
  const double total = body(root_).subtree_mass;
  for (int k = root_ + 1; k < body(root_).end; ++k) {
    if (body(k).dof < 0) continue;
    const Eigen::Vector3d v = com_jacobian_column(k, total);
    for (int a = 0; a < 3; ++a) jacp[a * nv_ + body(k).dof] = v[a];
  }
  const Pose& root = pose_[root_];
  const Eigen::Vector3d r = root.com_sub - root.xpos;
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d v = root.xmat.col(c).cross(r);
    for (int a = 0; a < 3; ++a) {
      jacp[a * nv_ + root_dof_ + c] = a == c ? 1.0 : 0.0;
      jacp[a * nv_ + root_dof_ + 3 + c] = v[a];
    }
  }
}

void RigidTree::gravity_bias(double* qfrc) const {
  // The bias is minus gravity's generalized force: -J_com,sub^T (m_sub g) per DoF.
  for (int k = root_ + 1; k < body(root_).end; ++k) {
    const Body& c = body(k);
    if (c.dof < 0) continue;
    const Pose& p = pose_[k];
    qfrc[c.dof] = -p.axis.cross(p.com_sub - p.anchor).dot(c.subtree_mass * gravity_);
  }
  const Pose& root = pose_[root_];
  const Eigen::Vector3d weight = body(root_).subtree_mass * gravity_;
  const Eigen::Vector3d r = root.com_sub - root.xpos;
  for (int c = 0; c < 3; ++c) {
    qfrc[root_dof_ + c] = -weight[c];
    qfrc[root_dof_ + 3 + c] = -root.xmat.col(c).cross(r).dot(weight);
  }
}

}  // namespace handoff
