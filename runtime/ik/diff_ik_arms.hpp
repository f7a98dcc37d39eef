// Differential-IK arm head for split-architecture baselines (paper, appendix D), compiled.
//
// The reference is the mink adapter in python/handoff_tools/eval/ik_adapter.py (DiffIKArms):
// two pelvis-relative wrist position tasks (cost 10, Levenberg-Marquardt damping 1e-3), a
// posture task toward the bent-elbow ready pose (cost 1e-4), solver damping 0.1, mink's
// configuration-limit rows (gain 0.95), every non-arm DoF frozen. With the frozen DoFs
// eliminated and the orientation retargeted each iteration, that QP is, over the arm DoFs,
//   H = sum_w c^2 Jp_w^T Jp_w + (p^2 + damping + mu) I,   g = sum_w c^2 Jp_w^T e_w + p^2 (q - q_ready),
//   mu = lm * sum_w c^2 |e_w|^2,   k (q_lo - q) <= dq <= k (q_hi - q),
// with e_w the wrist's world position error and Jp_w its translational Jacobian (MuJoCo's
// RigidTree's, as mj_jacBody; the pelvis Jacobian has no arm columns). Solved exactly by BoxQp, one
// independent block at a time (H couples two arm joints only through a wrist both move: the
// G1's two arms are two 7-variable QPs); the Python adapter hands mink's QP to daqp/quadprog, and
// tests check both give the same targets.
// The iteration (step clamp, tolerances, stall exit, hold-last-target when no step is
// found, optional low-pass) mirrors the Python adapter's step() line by line.
//
// One head serves the robot, the sim and the evaluation: the composite whole-body controller
// (controller/) runs it at the policy rate on the robot, EpisodeStepper runs it in evaluation
// episodes so they call no Python per policy step. Kinematics are RigidTree's (poses alone, no
// inertia): an iteration recomputes the arms' subtrees only, the frozen body is posed once a
// call. Allocated once; step() does not allocate. Out-of-reach targets end on the reach boundary (the QP's bounded step and the
// stall exit), never at NaN: a non-finite target is refused by set_targets().
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "common/robot_config.hpp"  // ConfigError
#include "ik/box_qp.hpp"
#include "kinematics/rigid_tree.hpp"

struct mjModel_;

namespace handoff {

// A head that cannot be built from its model and joint lists (a configuration problem).
class IkError : public ConfigError {
 public:
  using ConfigError::ConfigError;
};

struct DiffIkConfig {
  double wrist_cost = 10.0;
  double posture_cost = 1e-4;
  double lm_damping = 1e-3;
  double solver_damping = 0.1;
  int max_iters = 30;
  double rate_hz = 50.0;
  double pos_tol = 1e-3;        // m: both wrists this close, stop
  double step_tol = 1e-6;       // rad: step norm below this, stop
  double max_step_rad = 0.1;    // per-iteration joint step clamp (0 = off)
  double stall_tol = 1e-4;      // m: worst-wrist improvement below this, stop
  double lowpass_tau_s = 0.0;   // first-order low-pass on the output (0 = off)
  double limit_gain = 0.95;     // mink ConfigurationLimit gain
};

struct DiffIkStats {
  int64_t calls = 0;
  int64_t iterations = 0;
  int64_t infeasible = 0;
};

class DiffIkArms {
 public:
  // `model` is borrowed and must outlive this object. `motor_joints`: the robot's joint names
  // in motor order; `arm_motor_indices`: which motors the head drives (their targets come back
  // in this order); `ready`: the warm-start pose, one value per arm motor; `root_body` and
  // `wrist_bodies`: the frame the targets are in and the two bodies that track them.
  DiffIkArms(const mjModel_* model, const std::vector<std::string>& motor_joints,
             const std::vector<int>& arm_motor_indices, const std::vector<double>& ready, const DiffIkConfig& config,
             const std::string& root_body = "pelvis",
             const std::array<std::string, 2>& wrist_bodies = {"left_wrist_yaw_link", "right_wrist_yaw_link"});
  ~DiffIkArms();
  DiffIkArms(const DiffIkArms&) = delete;
  DiffIkArms& operator=(const DiffIkArms&) = delete;

  // Warm start: arms at the ready pose, the frozen joints from `q_motor` (motor order; null:
  // the model's qpos0). The ready pose is also the posture target.
  void reset(const double* q_motor);
  // Pelvis-frame wrist targets (3 values each). Returns false and keeps the previous targets
  // when any value is not finite (hold-last-target).
  bool set_targets(const double* left, const double* right);
  // One policy-rate call: refresh the frozen joints from `q_motor` (null: keep), iterate,
  // return the arm targets (arm_motor_indices order).
  const std::vector<double>& step(const double* q_motor);

  // Wrist position errors (m) in the head's own configuration.
  std::array<double, 2> errors() const;
  const DiffIkStats& stats() const { return stats_; }
  const std::vector<int>& arm_motor_indices() const { return arm_motor_indices_; }
  const std::vector<double>& output() const { return filtered_; }
  const DiffIkConfig& config() const { return config_; }
  // The head's kinematic tree: copies share its constant description (StanceSolver, gravity).
  const RigidTree& kinematics() const { return tree_; }
  // The head's full configuration (qpos), for tests.
  std::vector<double> qpos() const;

 private:
  void set_frozen(const double* q_motor);
  void update_kinematics();  // the whole tree
  void update_arms();        // the arms' subtrees, after only arm joints changed
  void world_errors(std::array<Eigen::Vector3d, 2>& e) const;

  const mjModel_* model_;
  RigidTree tree_;
  std::vector<double> qpos_;                // the head's configuration, the model's layout
  std::vector<int> arm_subtrees_;           // bodies whose subtrees hold every arm joint
  std::vector<int> posed_subtrees_;         // the root's children whose subtrees hold a wrist or the frame
  DiffIkConfig config_;
  std::vector<int> arm_motor_indices_, other_motor_indices_;
  std::vector<int> arm_qadr_;               // arm motor order
  std::vector<int> other_qadr_;
  std::vector<double> other_lo_, other_hi_; // frozen joints' ranges (clip), lo >= hi: unlimited
  std::vector<int> var_dof_, var_qadr_;     // QP variable k <-> arm DoF (sorted) and its qpos slot
  BoxQp::Vector var_lower_, var_upper_, var_ready_;
  int root_body_ = -1;
  std::array<int, 2> wrist_body_{};
  std::array<Eigen::Vector3d, 2> targets_{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  std::vector<double> ready_;               // arm motor order
  std::vector<double> output_, filtered_;
  std::vector<double> q_call_;              // this call's start (for hold-last-target)
  std::vector<double> jacp_;                // 3 x nv
  // One independent block of the QP: how many variables it holds (var_block_ / var_local_ say
  // which) and its work buffers.
  struct Block {
    int size = 0;
    BoxQp qp;
    BoxQp::Matrix H;
    BoxQp::Vector g, lb, ub, dq;
  };
  std::vector<Block> blocks_;
  std::vector<int> var_block_, var_local_;  // variable -> its block and its index there
  std::array<std::vector<int>, 2> wrist_vars_;  // the variables that move each wrist
  BoxQp::Vector dq_;
  DiffIkStats stats_;
};

}  // namespace handoff
