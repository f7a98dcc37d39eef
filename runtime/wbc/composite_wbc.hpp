// The composite whole-body controller: the whole 10-D command executed by replaceable
// modules around one locomotion policy (a `kind: composite` contract, wbc_spec.hpp).
//  - The base policy (legs and waist) gets (vx, vy, wz) and observes a masked state: the
//    masked joints read as the default pose / zero velocity, so arms it does not control
//    never push it out of the range it was trained on.
//  - The arms come from the differential IK toward pL, pR (pelvis frame), run once per
//    policy step from the measured joints; a non-finite wrist target keeps the last one.
//  - The root height z: with no velocity commanded (||(vx, vy, wz)|| < stance.velocity_gate)
//    and z more than stance.height_gate below nominal, legs and waist blend over
//    stance.blend_s from the base policy to the stance solution (stance/stance_solver.hpp:
//    feet where they were, pelvis at z, CoM over the middle of the support, stance gains and
//    gravity feed-forward); the height is held at the entry height until the blend is done.
//    A velocity command while low first brings the pelvis back to nominal (velocity held at
//    zero, hold = rising); within stance.return_tolerance of nominal the base policy takes over
//    again over the same blend, restarted as at POLICY entry. The base policy gets zero
//    velocity whenever it is not in sole charge.
// The controller calls, per policy step: begin_step() for the command the base policy gets,
// solve() (the IK and the stance: state and command only, so before the inference),
// observed_state() / observed_last_action() to build the base policy's observation, and
// compose() on its joint targets. Buffers are sized in configure(); nothing allocates per step.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "contract/policy_contract.hpp"
#include "common/robot_config.hpp"
#include "common/types.hpp"
#include "ik/diff_ik_arms.hpp"
#include "kinematics/rigid_tree.hpp"
#include "wbc/wbc_spec.hpp"

struct mjModel_;

namespace handoff {

enum class WbcMode : int8_t { kLocomotion = 0, kToStance = 1, kStance = 2, kToLocomotion = 3 };
// Why the base policy's velocity command is being held at zero.
enum class WbcHold : int8_t { kNone = 0, kStance = 1, kRising = 2, kBlending = 3 };
const char* to_string(WbcMode mode);
const char* to_string(WbcHold hold);

struct WbcStatus {
  WbcMode mode = WbcMode::kLocomotion;
  WbcHold hold = WbcHold::kNone;
  double blend = 0.0;               // 0 = all base policy, 1 = all stance
  double height_target = 0.0;       // m, the stance's current pelvis target (nominal in locomotion)
  double pelvis_height = 0.0;       // m, kinematic estimate (stance enabled only)
  std::array<double, 2> ik_error{}; // m, wrist errors in the IK's own configuration
  int64_t wrist_targets_rejected = 0;  // non-finite wrist targets (last ones kept)
  int64_t stance_failures = 0;         // stance solves that failed (previous solution kept)
};

class CompositeWbc {
 public:
  CompositeWbc();
  ~CompositeWbc();
  CompositeWbc(const CompositeWbc&) = delete;
  CompositeWbc& operator=(const CompositeWbc&) = delete;

  // Parses the contract's composite sections, loads the robot model, builds the IK.
  // Throws ContractError / IkError.
  void configure(const RobotConfig& robot, const PolicyContract& contract);
  bool configured() const { return configured_; }
  const WbcSpec& spec() const { return spec_; }

  // At POLICY entry: IK warm start from the measured joints, locomotion mode.
  void reset(const RobotState& state);

  // The state the base policy observes (masked joints replaced); one buffer, reused.
  const RobotState& observed_state(const RobotState& state);
  // The base policy's last action as it observes it (policy order; may be `last_action`).
  const double* observed_last_action(const double* last_action);

  // Chooses this policy step's mode from the command and the measured state, and writes the
  // command the base policy gets. Returns true when the base policy must restart its history
  // (it takes over again after a stance).
  bool begin_step(const RobotState& state, const CommandVector& command, CommandVector* base_command);
  // This step's arm targets (the IK), the arms' gravity feed-forward and, outside locomotion,
  // the stance solution. They depend on the state and the command only, so the caller may run
  // this before the base policy. Called after begin_step() with the same state (it reuses that
  // step's measurement).
  void solve(const RobotState& state, const CommandVector& command);
  // Over the base policy's `targets`: arms from solve(), legs and waist blended toward the
  // stance; writes the gains and feed-forward the tracker should use (motor order).
  void compose(double* targets, double* kp, double* kd, double* tau_ff);

  const WbcStatus& status() const { return status_; }
  const DiffIkArms& ik() const { return *ik_; }
  // Motor indices the IK drives, and the masked ones.
  const std::vector<int>& arm_motors() const { return arm_motors_; }
  const std::vector<int>& masked_motors() const { return masked_motors_; }

 private:
  WbcSpec spec_;
  bool configured_ = false;
  mjModel_* model_ = nullptr;
  std::unique_ptr<DiffIkArms> ik_;
  std::unique_ptr<RigidTree> gravity_tree_;  // the measured configuration (gravity feed-forward)
  std::vector<double> gravity_qpos_, gravity_qfrc_;
  std::vector<int> joint_qadr_, joint_dofadr_;  // motor order
  std::vector<int> arm_motors_, masked_motors_;
  std::vector<int> masked_policy_;     // masked joints' policy indices (last_action)
  std::vector<double> default_pose_;   // motor order
  std::vector<double> soft_lo_, soft_hi_;  // motor order: IK targets are clamped as actions are
  std::vector<double> contract_kp_, contract_kd_;  // motor order
  std::vector<double> arm_kp_, arm_kd_;            // contract gains with the arms' scales
  RobotState masked_state_;
  std::vector<double> masked_action_;
  std::vector<double> q_measured_;     // finite copy of the measured joints
  std::vector<double> dq_measured_;    // finite copy of the measured joint velocities
  WbcStatus status_;
  // Stance (configured when spec_.stance.enabled).
  std::unique_ptr<StanceSolver> stance_;
  std::vector<double> stance_q_, stance_kp_, stance_kd_, stance_ff_;  // last solution, motor order
  std::vector<double> gravity_;        // the stance's gravity torques at the measured pose, motor order
  std::vector<double> arm_targets_;    // solve()'s arm targets, arm_motors_ order, clamped
  std::vector<double> arm_ff_;         // solve()'s arm gravity feed-forward, motor order (0 off the arms)
  std::vector<int> body_motors_;       // legs and waist: the joints the stance blends
  double blend_time_ = 0.0;            // s into the current blend
  double entry_height_ = 0.0;          // m, measured at stance entry
  double nominal_height_ = 0.76;       // m, the contract's hold height

  // Arm gravity torques at the measured configuration into tau_ff (arm motors only).
  void arm_gravity(const RobotState& state, double* tau_ff);
  void gravity_torques(const RobotState& state, double* tau_ff);
  void measure(const RobotState& state);
  double blend_weight() const;
};

}  // namespace handoff
