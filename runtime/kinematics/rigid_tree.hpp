// Kinematics of a floating-base tree of hinge joints (the robot below its free root), with
// MuJoCo's conventions: body poses, joint anchors and axes, subtree centres of mass, point and
// CoM Jacobians in MuJoCo's column layout, and the static gravity force (mj_rne at zero
// velocity). It exists for solvers that evaluate a pose several times a tick: one mj_kinematics
// + mj_comPos pass costs ~2.3 us on the G1 because it computes every body's inertia and motion
// subspace; this computes the poses alone (~0.5 us), and a subtree alone when only that part
// moved (the legs in a stance Newton step).
//
// Conventions, as MuJoCo's: a hinge rotates by qpos - qpos0 about its axis through its anchor;
// the free root's velocity DoFs are translation in the world frame, then rotation about the
// root body's own axes. Bodies are in MuJoCo's order (parents before children, each subtree a
// contiguous range). Bodies outside the root's subtree (the floor, task objects) are ignored.
//
// Allocated in the constructor; posing and the Jacobians do not allocate (a copy allocates its
// own pose).
#pragma once

#include <memory>
#include <vector>

#include <Eigen/Dense>

struct mjModel_;

namespace handoff {

// Rotation matrix of the quaternion (w, x, y, z), normalized first (a non-zero norm expected).
Eigen::Matrix3d quat_to_rotation(const double* wxyz);

class RigidTree {
 public:
  // The tree below the free joint `model->jnt 0`'s body. Throws ConfigError when the root is
  // not a free joint, a body below it has a joint other than one hinge, or a body
  // compensates gravity (body_gravcomp: the static force would differ from MuJoCo's).
  explicit RigidTree(const mjModel_* model);
  // A copy shares the model's constant description (read-only) and owns its pose: several
  // poses of one robot in a tick then keep a single copy of the constants in cache.
  RigidTree(const RigidTree&) = default;
  RigidTree& operator=(const RigidTree&) = default;

  const mjModel_* model() const { return model_; }  // the model it describes (borrowed)
  int root() const { return root_; }
  int nv() const { return nv_; }
  int root_dof() const { return root_dof_; }
  // One past the last body of b's subtree.
  int subtree_end(int b) const { return body(b).end; }
  double mass(int b) const { return body(b).mass; }
  double subtree_mass(int b) const { return body(b).subtree_mass; }
  int dof(int b) const { return body(b).dof; }  // the body's hinge DoF, -1 without one
  int parent(int b) const { return body(b).parent; }

  // Every body of the tree: root at position p, rotation R; hinge angles from qpos (the
  // model's layout; only the tree's hinge slots are read).
  void forward(const Eigen::Vector3d& p, const Eigen::Matrix3d& R, const double* qpos);
  // Moves the root alone; its subtrees keep their poses until forward_subtree().
  void set_root(const Eigen::Vector3d& p, const Eigen::Matrix3d& R);
  // Bodies of b's subtree, from the current pose of b's parent.
  void forward_subtree(int b, const double* qpos);
  // Body b alone (below the root), from the current pose of its parent.
  void forward_body(int b, const double* qpos);
  // Subtree centres of mass of b's subtree (every body of it), from the current poses.
  void subtree_com(int b);

  const Eigen::Vector3d& pos(int b) const { return pose_[b].xpos; }
  const Eigen::Matrix3d& rot(int b) const { return pose_[b].xmat; }
  const Eigen::Vector3d& com(int b) const { return pose_[b].xipos; }  // the body's own centre of mass
  const Eigen::Vector3d& subtree_com_of(int b) const { return pose_[b].com_sub; }
  const Eigen::Vector3d& anchor(int b) const { return pose_[b].anchor; }  // hinge bodies
  const Eigen::Vector3d& axis(int b) const { return pose_[b].axis; }      // hinge bodies, world

  // Translational and rotational Jacobians (row-major 3 x nv, as mj_jac; either may be null)
  // of a world point moving with body b.
  void jacobian(int b, const Eigen::Vector3d& point, double* jacp, double* jacr) const;
  // Jacobian of the tree's centre of mass (row-major 3 x nv, as mj_jacSubtreeCom of the root);
  // needs subtree_com(root()).
  void com_jacobian(double* jacp) const;
  // The column of that Jacobian for hinge body b: its subtree's share of `total_mass` moving
  // about the hinge; needs subtree_com(b).
  Eigen::Vector3d com_jacobian_column(int b, double total_mass) const {
    const Pose& p = pose_[b];
    return (body(b).subtree_mass / total_mass) * p.axis.cross(p.com_sub - p.anchor);
  }
  // Generalized force of gravity as MuJoCo's bias at zero velocity (qfrc_bias, nv; DoFs
  // outside the tree untouched); needs subtree_com(root()).
  void gravity_bias(double* qfrc) const;

 private:
  // One body's constants, together: a pose pass reads them body by body, the fields every
  // pass needs first.
  struct Body {
    int parent = -1, end = 0, dof = -1, qadr = -1;
    bool offset = false;  // the hinge's anchor is off the body origin
    // A hinge about a coordinate axis of its parent's frame (the body unrotated, axis +-e_i):
    // its pose mixes two columns of the parent's rotation; -1 for any other hinge.
    int coordinate_axis = -1;
    double axis_sign = 1.0;
    double q0 = 0.0, mass = 0.0, subtree_mass = 0.0;
    Eigen::Vector3d pos = Eigen::Vector3d::Zero(), ipos = Eigen::Vector3d::Zero(), jnt_pos = Eigen::Vector3d::Zero();
    // A hinge body's rotation in its parent, rot Rot(axis, q) = P + cos q C + sin q S
    // (Rodrigues, with B = rot, P = B a a^T, C = B - P, S = B [a]x), and B a, B jnt_pos: a pose costs
    // one sincos and two 3x3 products per body (a coordinate-axis hinge: one sincos, 12 products).
    Eigen::Vector3d axis_local = Eigen::Vector3d::Zero(), anchor_local = Eigen::Vector3d::Zero();
    Eigen::Matrix3d rot = Eigen::Matrix3d::Identity(), rot_p = Eigen::Matrix3d::Zero(),
                    rot_c = Eigen::Matrix3d::Zero(), rot_s = Eigen::Matrix3d::Zero();
  };
  // One body's pose, world frame.
  struct Pose {
    Eigen::Matrix3d xmat = Eigen::Matrix3d::Identity();
    Eigen::Vector3d xpos = Eigen::Vector3d::Zero(), xipos = Eigen::Vector3d::Zero();
    Eigen::Vector3d anchor = Eigen::Vector3d::Zero(), axis = Eigen::Vector3d::Zero();
    Eigen::Vector3d com_sub = Eigen::Vector3d::Zero();
  };
  const Body& body(int b) const { return (*bodies_)[b]; }

  const mjModel_* model_ = nullptr;
  int root_ = 1, root_dof_ = 0, nv_ = 0;
  Eigen::Vector3d gravity_ = Eigen::Vector3d::Zero();
  std::shared_ptr<const std::vector<Body>> bodies_;
  std::vector<Pose> pose_;
};

}  // namespace handoff
