// Deploy-time velocity-space CoP filter (paper appendix C.1, last paragraph).
//
// Same barrier as the offline filter (python/handoff_tools/motion/cop_filter.py): static
// capture point = CoM_xy, support box = AABB of the 8 sole corners (4 per ankle-roll link,
// from the foot capsules) in the mid-feet heading frame, shrunk by delta; h = min distance
// to the box sides; grad h = the active side's normal. Same 7-DoF subspace (bilateral hip
// pitch, ankle pitch, ankle roll, waist pitch) and the same contact-consistent CoM Jacobian
// J_cc = J_c,j - J_c,b pinv(J_feet,b) J_feet,j (floating base eliminated through the stacked
// rigid double-support constraint J_feet v = 0, least squares).
//
// Velocity command: qdot = (q*_new - q_meas) / dt, the joint velocity the PD tracker is asked
// to realise over one control period dt. Predicted margin with the LIP lookahead
// T = dt + 1/omega0, omega0 = sqrt(g / z_com) (z_com = CoM height above the soles):
//   h_pred = h + T grad_h . J_cc,xy qdot.
// If h_pred < h_tgt the minimum-norm subspace correction u = (h_tgt - h_pred) / (T |a|^2) a,
// a = E^T J_cc,xy^T grad_h, is added (per-joint clipped to max_correction per tick, which
// keeps a_i u_i >= 0, so the filter never lowers h_pred) and q*_new += dt E u.
//
// Gate (proprioception only: joint encoders + pelvis IMU): active when
//   both soles level (tilt < max_foot_tilt) and at the same height (|dz| < max_foot_dz) in the
//   IMU-levelled kinematics -- a proxy for double support, since the G1 has no foot sensors;
//   |gyro| < max_gyro and the kinematic CoM speed |J_cc,xy dq| < max_com_speed (quasi-static,
//   mirroring the offline 0.2 m/s squat gate); optionally CoM height < max_com_height.
// Outside the gate the targets pass through untouched.
//
// Kinematics: MuJoCo's C API (mj_kinematics, mj_comPos, mj_jacSubtreeCom, mj_jac), not
// Pinocchio C++: MuJoCo is already linked into the runtime and reads mjlab's MJCF -- the model
// the policies are trained on -- directly; Pinocchio C++ would add the cmeel toolchain and
// ~12 s per TU. Python cross-checks it against Pinocchio (tests/python/test_cop_deploy.py).
// mjModel/mjData and all Eigen work buffers are allocated in configure(); apply() does not
// allocate.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "common/robot_config.hpp"  // PayloadMass

struct mjModel_;
struct mjData_;

namespace handoff {

struct CopFilterConfig {
  bool enabled = true;
  double delta = 0.02;          // m, box shrink per side (see cop_filter.py for why not 0.10)
  double h_tgt = 0.02;          // m
  double control_dt = 0.02;     // s, policy period (50 Hz)
  double gravity = 9.81;
  double max_correction = 0.05; // rad per joint per tick
  double max_foot_tilt = 0.10;  // rad
  double max_foot_dz = 0.02;    // m
  double max_gyro = 0.5;        // rad/s
  double max_com_speed = 0.2;   // m/s
  double max_com_height = 1e9;  // m, e.g. 0.55 to act only in squats
};

enum class CopGate : int { kActive = 0, kDisabled, kFeetNotLevel, kMoving, kTooHigh };

struct CopFilterResult {
  CopGate gate = CopGate::kDisabled;
  bool corrected = false;
  double h = 0.0;            // current margin
  double h_pred_raw = 0.0;   // predicted margin of the policy's command
  double h_pred = 0.0;       // predicted margin after the filter
  double lookahead = 0.0;    // T = dt + 1/omega0
};

class CopFilter {
 public:
  static constexpr int kJoints = 29;
  static constexpr int kSub = 7;
  static constexpr const char* kSubspaceJoints[kSub] = {
      "left_hip_pitch_joint",  "right_hip_pitch_joint",  "left_ankle_pitch_joint", "right_ankle_pitch_joint",
      "left_ankle_roll_joint", "right_ankle_roll_joint", "waist_pitch_joint"};

  CopFilter() = default;
  ~CopFilter();
  CopFilter(const CopFilter&) = delete;
  CopFilter& operator=(const CopFilter&) = delete;

  // mjcf_path: the raw robot MJCF (mjlab's g1.xml); joint_names: motor order (29).
  // lower/upper: target limits (soft limits) applied to the corrected joints; empty = none.
  // payload: masses the robot carries (robot YAML `payload`), welded to their bodies exactly
  // as the sim scene adds them (python/handoff_tools/sim/scene.py), so the CoM the filter
  // protects is the loaded robot's.
  void configure(const std::string& mjcf_path, const std::vector<std::string>& joint_names,
                 const CopFilterConfig& config, const std::vector<double>& lower = {},
                 const std::vector<double>& upper = {}, const std::vector<PayloadMass>& payload = {});
  bool configured() const { return model_ != nullptr; }
  CopFilterConfig& config() { return cfg_; }

  // Kinematics at (q motor order, pelvis orientation wxyz); base position at the origin.
  void evaluate(const double* q, const std::array<double, 4>& quat_wxyz);
  // Filters q_target (motor order) in place.
  const CopFilterResult& apply(const double* q_meas, const double* dq_meas, const std::array<double, 4>& quat_wxyz,
                               const std::array<double, 3>& gyro, double* q_target);

  // After evaluate(): diagnostics for tests.
  const Eigen::Vector3d& com() const { return com_; }
  const Eigen::Matrix<double, 3, kJoints>& com_jacobian_joints() const { return jc_j_; }  // motor order
  const Eigen::Matrix<double, 3, kJoints>& contact_consistent_jacobian() const { return jcc_; }
  double h() const { return h_; }
  const Eigen::Vector2d& grad_h() const { return grad_; }
  const Eigen::Matrix<double, 8, 3>& corners() const { return corners_w_; }
  const std::array<int, kSub>& subspace() const { return sub_; }
  const CopFilterResult& result() const { return result_; }
  double foot_tilt(int k) const { return tilt_[k]; }

 private:
  mjModel_* model_ = nullptr;
  mjData_* data_ = nullptr;
  CopFilterConfig cfg_;
  std::array<int, kJoints> qadr_{}, dadr_{};
  std::array<int, kSub> sub_{};
  std::array<int, 2> foot_body_{};
  int root_body_ = 1;
  Eigen::Matrix<double, 4, 3> corners_local_;
  std::vector<double> lower_, upper_;
  // Work buffers (row-major 3 x nv from MuJoCo).
  std::vector<double> jacp_, jacr_, jcom_;
  Eigen::Matrix<double, 12, 6> jf_b_;
  Eigen::Matrix<double, 12, kJoints> jf_j_;
  Eigen::Matrix<double, 3, 6> jc_b_;
  Eigen::Matrix<double, 3, kJoints> jc_j_, jcc_;
  Eigen::Matrix<double, 6, kJoints> base_map_;
  Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt_;
  Eigen::Matrix<double, 8, 3> corners_w_;
  Eigen::Vector3d com_;
  Eigen::Vector2d grad_;
  double h_ = 0.0, sole_z_ = 0.0, foot_dz_ = 0.0;
  std::array<double, 2> tilt_{};
  CopFilterResult result_;
};

}  // namespace handoff
