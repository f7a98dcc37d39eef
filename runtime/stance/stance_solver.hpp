// Stance whole-body solution for the composite controller: legs + waist hold the pelvis at a
// commanded height with both feet where they were at stance entry, the CoM over the middle of
// the support, while the arms stay with their own controller.
//
// Kinematics (policy rate). Frame: the "stance frame", origin on the floor at the midpoint of
// the two sole centres recorded by reset(), x along the feet's mean heading, z up (gravity
// from the IMU quaternion; no global position is needed). Unknowns x (15) = {pelvis x, y,
// 12 leg joints, pelvis pitch}; the pelvis is placed at height z with roll = yaw = 0. Equations
// (15): each sole-centre position (3) and foot orientation (3, flat, yaw as recorded), CoM xy
// = the CoM point (2), and one row from an active set on the ankle:
//   upright: pelvis pitch = 0;
//   lean:    mean ankle pitch = ankle_pitch_min, pelvis pitch free,
// the lean row taken only where the upright solution would bend the ankles past
// ankle_pitch_min (below ~0.63 m on the G1: with the pelvis upright the shins tilt forward
// until the ankles reach their dorsiflexion stop, -0.87 rad); the torso then leans forward and
// the hips go back, the CoM stays over the feet. Newton on the 15x15 system with analytic
// Jacobians (point and subtree-CoM Jacobians of the legs, rotation error 0.5 vee(E - E^T),
// E = R R_target^T, whose exact derivative is 0.5 (tr E I - E) J_rot), warm-started from the
// previous solution (at entry from the measured legs, knees bent at least kKneeWarmStart). A
// foot's six rows involve only its own leg and the pelvis, so each step eliminates the two
// 6x6 leg blocks and solves 3x3 for the pelvis: about a sixth of the arithmetic of the dense
// 15x15 normal equations and their factorisation. The kinematics are RigidTree's: the upper body
// (waist at its targets, arms as measured) is one rigid mass in the pelvis frame for a whole
// solve, so a Newton step recomputes the two legs alone. Its moment needs only the waist
// chain posed: what hangs from the chain (torso, arms, payload) keeps, in its anchor's frame,
// the moment the measured pose gives it.
//
// Balance (policy rate, through tau_ff; no 500 Hz part). Standing without stepping is an
// inverted pendulum on the ankles: the open-loop PD at the training gains falls. tau_ff =
//   gravity compensation of the measured pose with the weight carried by both feet:
//     tau = g_j - J_f,j^T f,  f = the least-norm foot wrenches with J_f,b^T f = g_b
//     (g = MuJoCo's bias force at zero velocity, J_f the stacked 6-D sole Jacobians);
//     it cancels gravity's toppling stiffness m g h, so the joint PD need not exceed it;
//   + CoM damping along x: the virtual force F = -D v_com,x (v_com = J_cc dq, the
//     contact-consistent CoM Jacobian with both feet fixed, low-passed) applied through the
//     two ankle pitch joints, tau = 0.5 J_cc,x,ankle^T F. It damps the sagittal sway mode
//     (~0.4 Hz), which the joint kd alone leaves at a damping ratio of ~0.06; the same
//     damping as a joint kd would need kd ~ 40 N m s/rad at the ankles, unstable at 500 Hz
//     explicit integration and noisy on encoders. Not applied laterally: ankle roll torque
//     beyond ~4 N m rolls a 5 cm wide foot onto its edge; the wide stance is stiff enough.
// plus stance gains: the training kp/kd scaled per joint group (StanceConfig).
//
// Everything is allocated in the constructor; solve() and pelvis_height() do not allocate.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "kinematics/rigid_tree.hpp"

struct mjModel_;

namespace handoff {

struct StanceConfig {
  // Height range, pelvis origin above the floor (the soles), gravity-aligned. Held in
  // MuJoCo (5 s, within 2 mm, no fall) from 0.45 to 0.78 m; 0.50 keeps a margin below
  // (knee ~1.9 rad, pelvis pitched 0.55 rad forward at 0.50).
  double min_height = 0.50;   // m
  double max_height = 0.78;   // m: legs nearly straight above (knee 0.38 rad at 0.78)
  double nominal_height = 0.76;  // m: the walker's default pelvis height
  // Commanded height is rate-limited inside solve() (the Newton warm start stays close and
  // the CoM moves quasi-statically); the reference starts at the measured height on reset().
  double height_rate = 0.3;   // m/s
  double policy_dt = 0.02;    // s: solve() period (50 Hz)

  // Stance gains = training kp/kd x these. kp x3 gives 2 x 85.5 N m/rad of ankle stiffness
  // on top of the gravity compensation; kd x ~sqrt(3) keeps each joint's PD damping ratio.
  // Measured (MuJoCo, 0.2 s pushes on the pelvis): x3 holds +-40 N fore-aft and 40 N sideways
  // at 0.55-0.76 m (sideways at 0.60 is the margin: 7 cm sway); x2 falls to 40 N sideways at
  // 0.60 m. Without a push x1 holds 0.60 m too: the gravity compensation, not the gain, is
  // what makes it stand; the gain is for disturbances and model error.
  double kp_scale_legs = 3.0;
  double kd_scale_legs = 1.75;
  double kp_scale_waist = 2.0;  // the waist carries the upper body (about half the mass) in the lean
  double kd_scale_waist = 1.4;
  double kp_scale_arms = 1.0;   // arms: the training gains (the caller may keep its own arm gains)
  double kd_scale_arms = 1.0;

  // CoM point: the midpoint of the two sole centres (the middle of the double-support
  // polygon; on the G1 ~0.04 m ahead of the ankles) plus this offset along the heading.
  double com_offset_x = 0.0;  // m
  // Waist targets (yaw, roll, pitch) in stance: straight, the torso leans with the pelvis.
  std::array<double, 3> waist_targets{0.0, 0.0, 0.0};  // rad
  // Lean row threshold: 0.05 rad inside the soft limit (-0.80) and 0.12 rad from the hard
  // stop (-0.87), room for tracking error and sway.
  double ankle_pitch_min = -0.75;  // rad

  bool gravity_feedforward = true;  // legs and waist
  // Arms: their own gravity torque, the same term CompositeWbc gives them in walker mode
  // (without it a forward arm sags ~0.3 rad at kp 14 N m/rad).
  bool arm_gravity_feedforward = true;
  // Sagittal CoM damping (0 = off): the sway after a fore-aft push settles in ~1 s instead of
  // ringing for several seconds (joint kd alone: damping ratio ~0.06).
  double com_damping = 200.0;       // N s/m
  double com_velocity_tau = 0.04;   // s, first-order low-pass on v_com (0 = off)

  // The Newton solve is skipped when the height reference is unchanged and no joint outside the
  // legs moved more than this since the last solve: the solution depends on the legs' unknowns
  // and on the rest of the body only through its CoM (5 mrad of arm motion moves it < 1 mm).
  double reuse_tolerance = 0.005;  // rad (0 = solve every call)
  int max_iters = 10;            // Newton steps per call (1 when tracking, 2-4 on a height ramp)
  // Stop once max |r| is below this: 5 um at the feet and CoM, 5 urad, a thousandth of what
  // the joint PD tracks. From the previous solution one Newton step lands below it when
  // tracking (the error squares: ~1e-6 after arm motion of 0.03 rad a call).
  double tolerance = 5e-6;       // m / rad
  double accept_tolerance = 1e-5;  // m / rad: max residual for a solution to be used
  double max_step = 0.2;         // rad (m): largest change of one unknown per iteration
};

struct StanceStats {
  long calls = 0, failures = 0, iterations = 0, reused = 0;  // reused: calls that skipped the solve
  double residual = 0.0;  // max |r| of the last solve
  bool lean = false;      // the ankle-limit row is active
};

class StanceSolver {
 public:
  static constexpr int kJoints = 29;
  static constexpr int kUnknowns = 15;  // pelvis x, y, 12 legs, pelvis pitch
  static constexpr double kKneeWarmStart = 0.3;  // rad: the least knee bend a solve starts from
  using Vector = Eigen::Matrix<double, kUnknowns, 1>;
  using Matrix = Eigen::Matrix<double, kUnknowns, kUnknowns>;
  // Leg joints in the unknowns' order, then waist; found by name in `motor_joints`.
  static constexpr const char* kLegJoints[12] = {
      "left_hip_pitch_joint",  "left_hip_roll_joint",  "left_hip_yaw_joint",  "left_knee_joint",
      "left_ankle_pitch_joint", "left_ankle_roll_joint", "right_hip_pitch_joint", "right_hip_roll_joint",
      "right_hip_yaw_joint",   "right_knee_joint",     "right_ankle_pitch_joint", "right_ankle_roll_joint"};
  static constexpr const char* kWaistJoints[3] = {"waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint"};

  // `model` borrowed (the robot MJCF with the payload the robot carries, e.g. the sim scene;
  // it must outlive this object), `motor_joints`: joint names in motor order (29), `kp`, `kd`:
  // the training gains in motor order. `kinematics`: a RigidTree of `model` whose constant
  // description the solver's trees share (null: built here). Throws ConfigError on a bad
  // config or model.
  StanceSolver(const mjModel_* model, const std::vector<std::string>& motor_joints, const std::vector<double>& kp,
               const std::vector<double>& kd, const StanceConfig& config, const RigidTree* kinematics = nullptr);
  ~StanceSolver();
  StanceSolver(const StanceSolver&) = delete;
  StanceSolver& operator=(const StanceSolver&) = delete;

  // On stance entry: records the feet from the measured joints (motor order) + IMU
  // quaternion (wxyz), warm-starts the solution there, starts the height reference at the
  // measured pelvis height. Non-finite input: nothing recorded, solve() returns false.
  void reset(const double* q_motor, const std::array<double, 4>& quat_wxyz);
  // One policy-rate call: z clamped to [min_height, max_height], rate-limited. Writes leg and
  // waist targets into `targets` (motor order), the stance kp, kd and tau_ff for all 29
  // joints. Returns false (and writes nothing) without a valid reset(), on non-finite input
  // or when Newton does not converge (caller holds the previous targets). No allocation.
  bool solve(double z, const double* q_motor, const double* dq_motor, const std::array<double, 4>& quat_wxyz,
             const std::array<double, 3>& gyro, double* targets, double* kp, double* kd, double* tau_ff);
  // Pelvis origin height above the lowest sole corner, gravity-aligned, from joints + IMU.
  // NaN for non-finite input (so "height > threshold" is false).
  double pelvis_height(const double* q_motor, const std::array<double, 4>& quat_wxyz);
  // Static gravity torques (motor order) at the measured pose, root at the origin with the
  // IMU orientation; false (nothing written) on non-finite input. The measured pose's forward
  // kinematics and gravity are evaluated once per pose: pelvis_height(), solve() and this
  // share them while the pose is unchanged.
  bool measured_gravity(const double* q_motor, const std::array<double, 4>& quat_wxyz, double* tau_motor);

  // --- for tests and diagnostics ---
  const StanceConfig& config() const { return config_; }
  const StanceStats& stats() const { return stats_; }
  double height_reference() const { return z_ref_; }
  const Vector& solution() const { return x_; }  // pelvis x, y (stance frame), legs, pitch
  bool lean() const { return lean_; }
  // Residual and Jacobian of the kinematic system at unknowns `x`, height z, arms from
  // `q_motor`, with the active row `lean`. This and stance_kinematics() load q_motor as the
  // measured pose with the pelvis upright (a later solve() with another orientation poses it
  // again).
  void residual(double z, const Vector& x, const double* q_motor, bool lean, Vector* r, Matrix* J);
  // World (stance-frame) sole-centre position and foot rotation of foot k (0 left) and the
  // CoM at unknowns x (FK on the private data).
  void stance_kinematics(double z, const Vector& x, const double* q_motor, std::array<Eigen::Vector3d, 2>* sole,
                         std::array<Eigen::Matrix3d, 2>* rot, Eigen::Vector3d* com);
  const std::array<Eigen::Vector3d, 2>& foot_targets() const { return foot_p_; }
  const std::array<Eigen::Matrix3d, 2>& foot_target_rotations() const { return foot_R_; }
  Eigen::Vector2d com_target() const { return com_target_; }
  // Feed-forward pieces at the measured pose (root at the origin, IMU orientation): the
  // gravity torques (motor order), the contact-consistent CoM Jacobian (3 x 29) and the
  // base velocity (6, MuJoCo free-joint convention) that keeps both feet fixed for dq.
  void measured_dynamics(const double* q_motor, const std::array<double, 4>& quat_wxyz, const double* dq_motor,
                         double* tau_gravity, Eigen::Matrix<double, 3, kJoints>* jcc, Eigen::Matrix<double, 6, 1>* v_base);
  const std::array<int, kJoints>& qpos_adr() const { return qadr_; }
  const std::array<int, kJoints>& dof_adr() const { return dadr_; }
  const std::array<int, 12>& leg_motors() const { return leg_; }
  const std::array<int, 3>& waist_motors() const { return waist_; }
  const std::array<int, 2>& foot_bodies() const { return foot_body_; }
  const Eigen::Vector3d& sole_centre_local() const { return sole_local_; }

 private:
  // What measured_tree_ holds for the measured pose (measured_q_, measured_quat_).
  enum class Measured { kNone, kKinematics, kGravity };
  // Loads the measured pose (root at the origin) and evaluates it up to `level` (kinematics;
  // or subtree CoMs + the gravity in qfrc_), skipping what measured_tree_ already holds for it.
  void load_measured(const double* q_motor, const std::array<double, 4>& quat_wxyz, Measured level);
  // The upper body for a solve: waist at its targets, arms from q_motor (the measured pose
  // with `quat_wxyz`), its mass moment in the pelvis frame.
  void load_upper_body(const double* q_motor, const std::array<double, 4>& quat_wxyz);
  // The legs at unknowns x with the pelvis at height z; the whole-body CoM into com_.
  void set_legs(double z, const Vector& x);
  // The residual at unknowns x (the legs posed there) and, unless J is null, its Jacobian.
  void evaluate(double z, const Vector& x, bool lean, Vector* r, Matrix* J);
  // The Jacobian at the pose evaluate() last set.
  void jacobian(bool lean, Matrix* J);
  // The Newton step -J_^-1 r_ by elimination (two 6 x 6 leg blocks, then 3 x 3 for the
  // pelvis); false, nothing usable in dx, when a block is near singular.
  bool structured_step(Vector* dx);
  // Newton from x_ with the upper body load_upper_body() last loaded.
  bool newton(double z, bool lean);
  bool can_reuse(const double* q_motor) const;

  const mjModel_* model_;
  RigidTree tree_;           // the stance pose, for the Newton steps
  RigidTree measured_tree_;  // the measured pose, shared by the height, balance and gravity
  StanceConfig config_;
  std::array<int, kJoints> qadr_{}, dadr_{};
  std::array<int, 12> leg_{};
  std::array<int, 3> waist_{};
  std::array<bool, kJoints> is_arm_{};
  std::array<int, 2> foot_body_{};
  int root_body_ = 1, root_dadr_ = 0;
  std::array<int, 2> leg_body_{};  // first body of each leg (its subtree is the leg)
  // The upper body: the waist joints' bodies and their ancestors (posed at the waist targets),
  // and the parts rigid on one of them or on the pelvis given the arms.
  struct RigidAnchor {
    int body;
    double mass;
    Eigen::Vector3d moment = Eigen::Vector3d::Zero();  // sum m (c - p_anchor), measured frame
  };
  struct RigidBody {
    int body, anchor;  // anchor: index into rigid_anchors_
  };
  std::vector<int> waist_bodies_;
  std::vector<RigidAnchor> rigid_anchors_;
  std::vector<RigidBody> rigid_bodies_;
  std::array<int, 12> leg_body_of_{};  // the body each leg joint moves, unknowns' order
  std::vector<double> qpos_;  // the model's layout, read by tree_
  double upper_mass_ = 0.0;  // constant
  Eigen::Vector3d upper_moment_ = Eigen::Vector3d::Zero();  // sum m c, pelvis frame
  Eigen::Vector3d com_ = Eigen::Vector3d::Zero();
  std::array<double, kJoints> kp_{}, kd_{};
  std::array<double, 12> leg_lo_{}, leg_hi_{};
  Eigen::Vector3d sole_local_ = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 4, 3> corners_local_;

  bool ready_ = false, lean_ = false, have_vcom_ = false;
  double z_ref_ = 0.0;
  std::array<Eigen::Vector3d, 2> foot_p_{};
  std::array<Eigen::Matrix3d, 2> foot_R_{};
  Eigen::Vector2d com_target_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d vcom_ = Eigen::Vector2d::Zero();
  Vector x_ = Vector::Zero(), x_prev_ = Vector::Zero();
  StanceStats stats_;
  // The inputs of the last accepted solve, for the reuse test.
  bool have_solution_ = false;
  double z_solved_ = 0.0;
  std::array<double, kJoints> q_solved_{};
  Measured measured_ = Measured::kNone;
  std::array<double, kJoints> measured_q_{};
  std::array<double, 4> measured_quat_{};

  // Work buffers (row-major 3 x nv as MuJoCo's Jacobians; qfrc nv).
  std::vector<double> jacp_, jacr_, jcom_, qfrc_;
  Vector r_;
  Matrix J_;
  Eigen::Matrix<double, 12, 6> jf_b_;
  std::array<Eigen::Matrix<double, 6, 6>, 2> jf_leg_;  // foot k's rows, its leg's joints
  Eigen::Matrix<double, 3, 6> jc_b_;
  Eigen::Matrix<double, 3, kJoints> jcc_;
  Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt_;
  std::array<double, kJoints> tau_g_{};
};

}  // namespace handoff
