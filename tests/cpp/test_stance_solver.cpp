// StanceSolver (runtime/stance): the kinematic stance solution (feet kept, pelvis height,
// CoM over the support middle), its Jacobians against finite differences, clamping, bad
// input, allocation-free solve(), and the closed loop in MuJoCo holding z = 0.60 m.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <vector>

#include "bench/allocation_counter.hpp"
#include "common/robot_config.hpp"
#include "sim_bridge/mujoco_sim.hpp"
#include "stance/stance_solver.hpp"

namespace handoff {
namespace {

using Q = std::array<double, 4>;
constexpr Q kUpright{1.0, 0.0, 0.0, 0.0};
constexpr std::array<double, 3> kNoGyro{0.0, 0.0, 0.0};

struct StanceTest : ::testing::Test {
  void SetUp() override {
    if (!std::filesystem::exists(HANDOFF_SCENE_XML)) GTEST_SKIP() << "scene not generated: " << HANDOFF_SCENE_XML;
    robot = RobotConfig::load(std::string(HANDOFF_SOURCE_DIR) + "/config/robots/g1_29dof.yaml");
    char error[1000] = "";
    // The scene: the robot MJCF with the payload the sim (and the robot) carries.
    model = mj_loadXML(HANDOFF_SCENE_XML, nullptr, error, sizeof error);
    ASSERT_NE(model, nullptr) << error;
    names = robot.joint_names();
    for (const JointSpec& j : robot.joints) {
      kp.push_back(j.kp);
      kd.push_back(j.kd);
    }
    q = robot.default_pose();
    dq.assign(29, 0.0);
    out_q.assign(29, 0.0);
    out_kp.assign(29, 0.0);
    out_kd.assign(29, 0.0);
    out_ff.assign(29, 0.0);
  }
  void TearDown() override {
    if (model != nullptr) mj_deleteModel(model);
  }
  bool solve(StanceSolver& s, double z) {
    return s.solve(z, q.data(), dq.data(), kUpright, kNoGyro, out_q.data(), out_kp.data(), out_kd.data(), out_ff.data());
  }
  // Calls solve() until the rate-limited reference reaches z (clamped).
  void settle(StanceSolver& s, double z) {
    for (int i = 0; i < 200; ++i) ASSERT_TRUE(solve(s, z)) << "z " << z << " call " << i;
  }

  RobotConfig robot;
  mjModel* model = nullptr;
  std::vector<std::string> names;
  std::vector<double> kp, kd, q, dq, out_q, out_kp, out_kd, out_ff;
};

// Sole centres of the feet (world) for joints q (motor order) and pelvis orientation quat,
// on a private mjData of the test's own; `yaw`: the feet's headings.
std::array<Eigen::Vector3d, 2> soles(const mjModel* m, const StanceSolver& s, const std::vector<double>& q, const Q& quat,
                                     std::array<double, 2>* yaw) {
  mjData* d = mj_makeData(m);
  for (int a = 0; a < 4; ++a) d->qpos[3 + a] = quat[a];
  for (int i = 0; i < 29; ++i) d->qpos[s.qpos_adr()[i]] = q[i];
  mj_kinematics(m, d);
  std::array<Eigen::Vector3d, 2> p;
  for (int k = 0; k < 2; ++k) {
    const int b = s.foot_bodies()[k];
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r) for (int c = 0; c < 3; ++c) R(r, c) = d->xmat[9 * b + 3 * r + c];
    p[k] = Eigen::Vector3d(d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]) + R * s.sole_centre_local();
    (*yaw)[k] = std::atan2(R(1, 0), R(0, 0));
  }
  mj_deleteData(d);
  return p;
}

TEST_F(StanceTest, SolutionKeepsFeetHeightAndCom) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  // Enter from a pose with the pelvis pitched and yawed a little: the feet are recorded in
  // the gravity-aligned frame, whatever the pelvis does.
  const Q tilted{0.9985, 0.01, 0.03, 0.04};
  s.reset(q.data(), tilted);
  std::array<double, 2> entry_yaw{};
  const std::array<Eigen::Vector3d, 2> entry = soles(model, s, q, tilted, &entry_yaw);
  const Eigen::Vector3d entry_gap = entry[0] - entry[1];
  for (double z : {0.78, 0.76, 0.70, 0.65, 0.60, 0.55, 0.50}) {
    settle(s, z);
    ASSERT_NEAR(s.height_reference(), z, 1e-12);
    std::array<Eigen::Vector3d, 2> sole;
    std::array<Eigen::Matrix3d, 2> rot;
    Eigen::Vector3d com;
    s.stance_kinematics(z, s.solution(), q.data(), &sole, &rot, &com);
    for (int k = 0; k < 2; ++k) {
      EXPECT_LT((sole[k] - s.foot_targets()[k]).norm(), 1e-3) << "foot " << k << " z " << z;
      EXPECT_NEAR(sole[k][2], 0.0, 1e-3);                      // on the floor
      EXPECT_NEAR(rot[k](2, 2), 1.0, 1e-6) << "foot flat";     // sole normal vertical
    }
    // Where reset() recorded them: the same horizontal gap, seen from the left foot's heading
    // (the stance frame is the entry's world turned about z), and the same relative yaw.
    const Eigen::Vector3d gap = sole[0] - sole[1];
    const double yaw_l = std::atan2(rot[0](1, 0), rot[0](0, 0)), yaw_r = std::atan2(rot[1](1, 0), rot[1](0, 0));
    EXPECT_NEAR(gap.head<2>().norm(), entry_gap.head<2>().norm(), 1e-3);
    EXPECT_NEAR(std::remainder(std::atan2(gap[1], gap[0]) - yaw_l - std::atan2(entry_gap[1], entry_gap[0]) + entry_yaw[0],
                               2 * M_PI), 0.0, 1e-3 / gap.norm());
    // Each foot's yaw row holds to the solver's tolerance.
    EXPECT_NEAR(std::remainder(yaw_l - yaw_r - entry_yaw[0] + entry_yaw[1], 2 * M_PI), 0.0, 2 * s.config().tolerance);
    // Pelvis height: by construction z above the soles, and what pelvis_height() measures on
    // the solution's joints with the solution's pelvis orientation.
    const double pitch = s.solution()[14];
    std::vector<double> qs = q;  // arms as measured, legs and waist from the solution
    for (int i : s.leg_motors()) qs[i] = out_q[i];
    for (int i : s.waist_motors()) qs[i] = out_q[i];
    EXPECT_NEAR(s.pelvis_height(qs.data(), {std::cos(pitch / 2), 0.0, std::sin(pitch / 2), 0.0}), z, 1e-3) << z;
    // CoM over the chosen point: the midpoint of the sole centres.
    const Eigen::Vector3d mid = 0.5 * (sole[0] + sole[1]);
    EXPECT_LT((com.head<2>() - mid.head<2>()).norm(), 1e-3) << z;
    EXPECT_LT((com.head<2>() - s.com_target()).norm(), 1e-3) << z;
    // Upright above the ankle limit, leaning with the ankles at the limit below it.
    if (z >= 0.65) {
      EXPECT_FALSE(s.lean()) << z;
      EXPECT_NEAR(pitch, 0.0, 1e-9);
    } else {
      EXPECT_TRUE(s.lean()) << z;
      EXPECT_GT(pitch, 0.0);
      EXPECT_NEAR(0.5 * (out_q[4] + out_q[10]), s.config().ankle_pitch_min, 1e-6);
    }
    for (int k = 0; k < 12; ++k) {
      const JointSpec& j = robot.joints[s.leg_motors()[k]];
      EXPECT_GE(out_q[s.leg_motors()[k]], j.pos_limit[0]);
      EXPECT_LE(out_q[s.leg_motors()[k]], j.pos_limit[1]);
    }
  }
  // Gains: legs x3 / x1.75, waist x2 / x1.4, arms unchanged, with their gravity torque.
  EXPECT_NEAR(out_kp[3], 3.0 * kp[3], 1e-12);
  EXPECT_NEAR(out_kd[4], 1.75 * kd[4], 1e-12);
  EXPECT_NEAR(out_kp[13], 2.0 * kp[13], 1e-12);
  EXPECT_NEAR(out_kp[20], kp[20], 1e-12);
  EXPECT_GT(std::abs(out_ff[15]), 0.1) << "left shoulder pitch carries the arm";
}

// The CoM the solve balances is MuJoCo's at the stance pose: pelvis and legs from the
// solution, the waist at its targets, the arms as measured (the upper body's rigid parts come
// from the measured pose, whatever the pelvis orientation it was measured with).
TEST_F(StanceTest, StanceComIsMujocosWithWaistTargetsAndMovedArms) {
  StanceConfig config;
  config.waist_targets = {0.12, -0.06, 0.25};
  StanceSolver s(model, names, kp, kd, config);
  std::vector<double> arms = q;
  for (int i = 0; i < 29; ++i) {
    const bool body = std::find(s.leg_motors().begin(), s.leg_motors().end(), i) != s.leg_motors().end() ||
                      std::find(s.waist_motors().begin(), s.waist_motors().end(), i) != s.waist_motors().end();
    if (!body) arms[i] += 0.3 * std::sin(1.7 * i + 0.4);
  }
  q = arms;
  const Q tilted{0.9974, 0.02, 0.06, 0.03};
  s.reset(q.data(), tilted);
  for (int i = 0; i < 200; ++i) {
    ASSERT_TRUE(s.solve(0.62, q.data(), dq.data(), tilted, kNoGyro, out_q.data(), out_kp.data(), out_kd.data(),
                        out_ff.data()));
  }
  StanceSolver upright(model, names, kp, kd, config);
  upright.reset(q.data(), tilted);  // the same feet and height reference
  for (int i = 0; i < 200; ++i) ASSERT_TRUE(solve(upright, 0.62));
  for (int k = 0; k < StanceSolver::kUnknowns; ++k) EXPECT_NEAR(s.solution()[k], upright.solution()[k], 1e-9) << k;

  std::array<Eigen::Vector3d, 2> sole;
  std::array<Eigen::Matrix3d, 2> rot;
  Eigen::Vector3d com;
  s.stance_kinematics(0.62, s.solution(), q.data(), &sole, &rot, &com);
  mjData* d = mj_makeData(model);
  const StanceSolver::Vector& x = s.solution();
  d->qpos[0] = x[0];
  d->qpos[1] = x[1];
  d->qpos[2] = 0.62;
  d->qpos[3] = std::cos(x[14] / 2);
  d->qpos[5] = std::sin(x[14] / 2);
  for (int i = 0; i < 29; ++i) d->qpos[s.qpos_adr()[i]] = q[i];
  for (int k = 0; k < 12; ++k) d->qpos[s.qpos_adr()[s.leg_motors()[k]]] = x[2 + k];
  for (int k = 0; k < 3; ++k) d->qpos[s.qpos_adr()[s.waist_motors()[k]]] = config.waist_targets[k];
  mj_kinematics(model, d);
  mj_comPos(model, d);
  const int root = model->jnt_bodyid[0];
  const Eigen::Vector3d mj_com(d->subtree_com[3 * root], d->subtree_com[3 * root + 1], d->subtree_com[3 * root + 2]);
  mj_deleteData(d);
  EXPECT_LT((com - mj_com).norm(), 1e-12) << "stance " << com.transpose() << ", MuJoCo " << mj_com.transpose();
  EXPECT_LT((com.head<2>() - s.com_target()).norm(), std::sqrt(2.0) * config.tolerance);  // two rows
}

TEST_F(StanceTest, ResidualJacobianMatchesFiniteDifferences) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  s.reset(q.data(), kUpright);
  settle(s, 0.62);
  for (bool lean : {false, true}) {
    // Away from the solution, so every term (incl. the rotation error) is exercised.
    StanceSolver::Vector x = s.solution();
    for (int c = 0; c < StanceSolver::kUnknowns; ++c) x[c] += 0.03 * std::sin(1.0 + 2.0 * c);
    StanceSolver::Vector r0, rp, rm;
    StanceSolver::Matrix J, Jtmp;
    s.residual(0.62, x, q.data(), lean, &r0, &J);
    const double h = 1e-6;
    double worst = 0.0;
    for (int c = 0; c < StanceSolver::kUnknowns; ++c) {
      StanceSolver::Vector xp = x, xm = x;
      xp[c] += h;
      xm[c] -= h;
      s.residual(0.62, xp, q.data(), lean, &rp, &Jtmp);
      s.residual(0.62, xm, q.data(), lean, &rm, &Jtmp);
      const StanceSolver::Vector fd = (rp - rm) / (2 * h);
      worst = std::max(worst, (fd - J.col(c)).cwiseAbs().maxCoeff());
    }
    EXPECT_LT(worst, 1e-6) << "lean " << lean;
  }
}

// Entering the stance with straight knees, the solve still finds the bent-knee solution (Newton
// from the straight pose converges on the branch bending them backwards, past their limit).
TEST_F(StanceTest, StraightKneesAtEntryStillSquat) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  s.reset(q.data(), kUpright);
  settle(s, 0.70);
  const StanceSolver::Vector bent = s.solution();
  std::vector<double> straight = q;
  for (const char* joint : {"left_hip_pitch_joint", "left_knee_joint", "left_ankle_pitch_joint", "right_hip_pitch_joint",
                            "right_knee_joint", "right_ankle_pitch_joint"}) {
    straight[robot.joint_index(joint)] = 0.0;
  }
  StanceSolver t(model, names, kp, kd, StanceConfig{});
  t.reset(straight.data(), kUpright);
  settle(t, 0.70);
  StanceSolver::Vector r;
  StanceSolver::Matrix J;
  t.residual(t.height_reference(), t.solution(), q.data(), t.lean(), &r, &J);
  EXPECT_LT(r.cwiseAbs().maxCoeff(), t.config().tolerance);
  // The feet are recorded from another pose (a wider gap), so the bend differs a little.
  for (int k : {3, 9}) {
    EXPECT_GT(t.solution()[2 + k], 0.5) << "knee " << k;
    EXPECT_NEAR(t.solution()[2 + k], bent[2 + k], 0.1) << "knee " << k;
  }
}

TEST_F(StanceTest, SharedKinematicsMustDescribeTheModel) {
  RigidTree same(model);
  StanceSolver shared(model, names, kp, kd, StanceConfig{}, &same);
  StanceSolver own(model, names, kp, kd, StanceConfig{});
  shared.reset(q.data(), kUpright);
  own.reset(q.data(), kUpright);
  settle(shared, 0.62);
  std::vector<double> own_q(29);
  for (int i = 0; i < 200; ++i) {
    ASSERT_TRUE(own.solve(0.62, q.data(), dq.data(), kUpright, kNoGyro, own_q.data(), out_kp.data(), out_kd.data(),
                          out_ff.data()));
  }
  EXPECT_EQ(own_q, out_q) << "sharing the description changes nothing";
  char error[1000] = "";
  mjModel* other = mj_loadXML(HANDOFF_SCENE_XML, nullptr, error, sizeof error);
  ASSERT_NE(other, nullptr) << error;
  RigidTree foreign(other);
  EXPECT_THROW(StanceSolver(model, names, kp, kd, StanceConfig{}, &foreign), ConfigError);
  mj_deleteModel(other);
}

TEST_F(StanceTest, ContactConsistentJacobianMatchesFiniteDifferences) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  const Q quat{0.999, 0.02, 0.035, 0.01};
  std::vector<double> qm = q;
  for (int i = 0; i < 29; ++i) qm[i] += 0.05 * std::cos(0.7 * i);
  const int nv = model->nv;
  mjData* d = mj_makeData(model);
  auto pose = [&](const std::vector<double>& qpos_motor) {
    mj_resetData(model, d);
    for (int a = 0; a < 4; ++a) d->qpos[3 + a] = quat[a];
    for (int i = 0; i < 29; ++i) d->qpos[s.qpos_adr()[i]] = qpos_motor[i];
  };
  auto sole_of = [&](int k) -> Eigen::Vector3d {  // a value, not an expression on the local R
    const int b = s.foot_bodies()[k];
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r) for (int c = 0; c < 3; ++c) R(r, c) = d->xmat[9 * b + 3 * r + c];
    return Eigen::Vector3d(d->xpos[3 * b], d->xpos[3 * b + 1], d->xpos[3 * b + 2]) + R * s.sole_centre_local();
  };
  // A motion with both feet fixed: a base twist and upper-body joint speeds, the leg speeds
  // solved from the stacked sole constraint J_f,legs dq_legs = -(J_f,rest qvel_rest).
  pose(qm);
  mj_kinematics(model, d);
  mj_comPos(model, d);
  std::vector<double> qvel(nv, 0.0), jacp(3 * nv), jacr(3 * nv);
  const double twist[6] = {0.1, -0.2, 0.05, 0.3, -0.1, 0.2};
  for (int c = 0; c < 6; ++c) qvel[c] = twist[c];
  for (int i = 12; i < 29; ++i) qvel[s.dof_adr()[i]] = std::sin(0.3 + 1.3 * i);
  Eigen::Matrix<double, 12, 12> A;
  Eigen::Matrix<double, 12, 1> rhs;
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d p = sole_of(k);
    mj_jac(model, d, jacp.data(), jacr.data(), p.data(), s.foot_bodies()[k]);
    for (int a = 0; a < 6; ++a) {
      const double* row = a < 3 ? &jacp[a * nv] : &jacr[(a - 3) * nv];
      double sum = 0.0;
      for (int v = 0; v < nv; ++v) sum += row[v] * qvel[v];
      rhs[6 * k + a] = -sum;
      for (int l = 0; l < 12; ++l) A(6 * k + a, l) = row[s.dof_adr()[s.leg_motors()[l]]];
    }
  }
  const Eigen::Matrix<double, 12, 1> legs = A.partialPivLu().solve(rhs);
  for (int l = 0; l < 12; ++l) qvel[s.dof_adr()[s.leg_motors()[l]]] = legs[l];
  std::vector<double> v(29);
  for (int i = 0; i < 29; ++i) v[i] = qvel[s.dof_adr()[i]];

  std::vector<double> tau(29);
  Eigen::Matrix<double, 3, 29> jcc;
  Eigen::Matrix<double, 6, 1> vb;
  s.measured_dynamics(qm.data(), quat, v.data(), tau.data(), &jcc, &vb);
  for (int c = 0; c < 6; ++c) EXPECT_NEAR(vb[c], twist[c], 1e-9) << "base velocity that keeps the feet fixed";
  auto at = [&](double t, Eigen::Vector3d* com, std::array<Eigen::Vector3d, 2>* sole) {
    pose(qm);
    mj_integratePos(model, d->qpos, qvel.data(), t);
    mj_kinematics(model, d);
    mj_comPos(model, d);
    *com = Eigen::Vector3d(d->subtree_com[3], d->subtree_com[4], d->subtree_com[5]);
    for (int k = 0; k < 2; ++k) (*sole)[k] = sole_of(k);
  };
  const double h = 1e-6;
  Eigen::Vector3d cp, cm;
  std::array<Eigen::Vector3d, 2> sp, sm;
  at(h, &cp, &sp);
  at(-h, &cm, &sm);
  mj_deleteData(d);
  const Eigen::Map<const Eigen::Matrix<double, 29, 1>> vv(v.data());
  EXPECT_LT(((cp - cm) / (2 * h) - jcc * vv).cwiseAbs().maxCoeff(), 1e-6) << "CoM velocity = J_cc dq";
  for (int k = 0; k < 2; ++k) EXPECT_LT(((sp[k] - sm[k]) / (2 * h)).norm(), 1e-6) << "sole " << k << " moved";
  for (double t : tau) EXPECT_TRUE(std::isfinite(t));  // the gravity torques at this pose
}

// The measured pose is evaluated once and shared by pelvis_height(), solve() and
// measured_gravity(): whatever ran before on the solver's data (another pose, a Newton solve
// on the stance pose), the gravity equals MuJoCo's own at that pose.
TEST_F(StanceTest, MeasuredGravityIsThePosesOwnWhateverRanBefore) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  mjData* d = mj_makeData(model);
  auto reference = [&](const std::vector<double>& qm, const Q& quat) {
    mj_resetData(model, d);
    d->qpos[3] = quat[0];
    d->qpos[4] = quat[1];
    d->qpos[5] = quat[2];
    d->qpos[6] = quat[3];
    for (int i = 0; i < 29; ++i) d->qpos[s.qpos_adr()[i]] = qm[i];
    mj_forward(model, d);
    std::vector<double> tau(29);
    for (int i = 0; i < 29; ++i) tau[i] = d->qfrc_bias[s.dof_adr()[i]];
    return tau;
  };
  std::vector<double> qa = q, qb = q;
  for (int i = 15; i < 29; ++i) qb[i] += 0.3 * std::sin(1.7 * i);  // waist and arms moved
  const Q tilted{std::cos(0.05), std::sin(0.05), 0.0, 0.0};
  const std::vector<double> ref_a = reference(qa, kUpright), ref_b = reference(qb, tilted);
  mj_deleteData(d);
  std::vector<double> tau(29, 0.0);
  auto expect = [&](const std::vector<double>& ref, const char* what) {
    for (int i = 0; i < 29; ++i) EXPECT_NEAR(tau[i], ref[i], 1e-9) << what << ", joint " << names[i];
  };
  ASSERT_TRUE(s.measured_gravity(qa.data(), kUpright, tau.data()));
  expect(ref_a, "fresh");
  (void)s.pelvis_height(qb.data(), tilted);  // kinematics of pose b only
  ASSERT_TRUE(s.measured_gravity(qb.data(), tilted, tau.data()));
  expect(ref_b, "after pelvis_height of the same pose");
  ASSERT_TRUE(s.measured_gravity(qa.data(), kUpright, tau.data()));
  expect(ref_a, "back to pose a");
  s.reset(qa.data(), kUpright);
  ASSERT_TRUE(solve(s, 0.62));  // Newton on the stance pose, then the measured dynamics
  ASSERT_TRUE(s.measured_gravity(qa.data(), kUpright, tau.data()));
  expect(ref_a, "after a solve");
  Eigen::Vector3d com;
  std::array<Eigen::Vector3d, 2> sole;
  std::array<Eigen::Matrix3d, 2> rot;
  s.stance_kinematics(0.6, s.solution(), qa.data(), &sole, &rot, &com);  // overwrites the data
  ASSERT_TRUE(s.measured_gravity(qa.data(), kUpright, tau.data()));
  expect(ref_a, "after the stance kinematics");
  std::vector<double> bad = qa;
  bad[20] = std::numeric_limits<double>::quiet_NaN();
  tau.assign(29, 7.0);
  EXPECT_FALSE(s.measured_gravity(bad.data(), kUpright, tau.data()));
  EXPECT_FALSE(s.measured_gravity(qa.data(), {0.0, 0.0, 0.0, 0.0}, tau.data()));
  for (double t : tau) EXPECT_EQ(t, 7.0) << "nothing written on bad input";
}

// Tracking moving arms, a solve takes one Newton step from the last solution: the solution it
// keeps meets the feet, CoM and pitch rows to the tolerance.
TEST_F(StanceTest, TrackingTakesOneStepAndMeetsTheTolerance) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  s.reset(q.data(), kUpright);
  settle(s, 0.62);
  const long iterations = s.stats().iterations, calls = s.stats().calls;
  StanceSolver::Vector r;
  StanceSolver::Matrix J;
  for (int k = 0; k < 50; ++k) {
    for (int i = 15; i < 29; ++i) q[i] = robot.default_pose()[i] + 0.3 * std::sin(0.1 * k + i);  // ~0.03 rad a call
    ASSERT_TRUE(solve(s, 0.62)) << k;
    s.residual(s.height_reference(), s.solution(), q.data(), s.lean(), &r, &J);
    EXPECT_LT(r.cwiseAbs().maxCoeff(), s.config().tolerance) << "call " << k;
  }
  const double per_call = double(s.stats().iterations - iterations) / double(s.stats().calls - calls);
  EXPECT_LE(per_call, 1.1) << "Newton steps per tracking call";
}

TEST_F(StanceTest, HeightIsClampedAndRateLimited) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  s.reset(q.data(), kUpright);
  const double start = s.height_reference();
  EXPECT_NEAR(start, 0.757, 0.003);  // the keyframe pose: pelvis 0.76 m, soles 3 mm above the floor
  ASSERT_TRUE(solve(s, 0.2));
  EXPECT_NEAR(s.height_reference(), start - 0.3 * 0.02, 1e-12);  // 0.3 m/s at 50 Hz
  settle(s, 0.2);
  EXPECT_DOUBLE_EQ(s.height_reference(), s.config().min_height);
  settle(s, 1.5);
  EXPECT_DOUBLE_EQ(s.height_reference(), s.config().max_height);
}

// At a held height the solve is skipped while the arms stay within reuse_tolerance, and the
// targets are those of a fresh solve; an arm moving past it, or a new height, solves again.
TEST_F(StanceTest, UnchangedInputsReuseTheSolution) {
  StanceConfig config;
  StanceSolver s(model, names, kp, kd, config);
  s.reset(q.data(), kUpright);
  settle(s, 0.62);
  const long solved_before = s.stats().calls - s.stats().reused;
  ASSERT_TRUE(solve(s, 0.62));
  EXPECT_EQ(s.stats().calls - s.stats().reused, solved_before);  // reused
  const std::vector<double> reused_targets = out_q;

  config.reuse_tolerance = 0.0;  // the same call, always solved
  StanceSolver fresh(model, names, kp, kd, config);
  fresh.reset(q.data(), kUpright);
  settle(fresh, 0.62);
  ASSERT_TRUE(solve(fresh, 0.62));
  EXPECT_EQ(fresh.stats().reused, 0);
  for (int i = 0; i < 29; ++i) EXPECT_NEAR(reused_targets[i], out_q[i], 1e-9) << names[i];

  const int elbow = robot.joint_index("left_elbow_joint");
  q[elbow] += 2.0 * s.config().reuse_tolerance;  // an arm moved: the CoM moved, solve again
  const long reused = s.stats().reused;
  ASSERT_TRUE(solve(s, 0.62));
  EXPECT_EQ(s.stats().reused, reused);
  const int knee = robot.joint_index("left_knee_joint");
  q[knee] += 0.1;  // a leg's measured angle is not an input: reused
  ASSERT_TRUE(solve(s, 0.62));
  EXPECT_EQ(s.stats().reused, reused + 1);
  ASSERT_TRUE(solve(s, 0.60));  // a new height: solved
  EXPECT_EQ(s.stats().reused, reused + 1);
}

TEST_F(StanceTest, NonFiniteInputReturnsFalseAndWritesNothing) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  EXPECT_FALSE(solve(s, 0.7)) << "no reset yet";
  s.reset(q.data(), kUpright);
  ASSERT_TRUE(solve(s, 0.7));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::fill(out_q.begin(), out_q.end(), 7.0);
  std::fill(out_ff.begin(), out_ff.end(), 7.0);
  auto untouched = [&] {
    for (int i = 0; i < 29; ++i) {
      if (out_q[i] != 7.0 || out_ff[i] != 7.0) return false;
    }
    return true;
  };
  EXPECT_FALSE(solve(s, nan));
  EXPECT_TRUE(untouched());
  q[3] = nan;
  EXPECT_FALSE(solve(s, 0.7));
  EXPECT_TRUE(untouched());
  EXPECT_TRUE(std::isnan(s.pelvis_height(q.data(), kUpright)));
  q[3] = robot.joints[3].default_pos;
  dq[5] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(solve(s, 0.7));
  dq[5] = 0.0;
  EXPECT_FALSE(s.solve(0.7, q.data(), dq.data(), {nan, 0, 0, 0}, kNoGyro, out_q.data(), out_kp.data(), out_kd.data(),
                       out_ff.data()));
  EXPECT_FALSE(s.solve(0.7, q.data(), dq.data(), kUpright, {0, nan, 0}, out_q.data(), out_kp.data(), out_kd.data(),
                       out_ff.data()));
  EXPECT_TRUE(untouched());
  // A bad reset leaves the solver unusable until a good one.
  s.reset(q.data(), {0, 0, 0, 0});
  EXPECT_FALSE(solve(s, 0.7));
  s.reset(q.data(), kUpright);
  ASSERT_TRUE(solve(s, 0.7));
  for (int i = 0; i < 29; ++i) EXPECT_TRUE(std::isfinite(out_q[i]) && std::isfinite(out_ff[i]));
}

TEST_F(StanceTest, BadConfigThrows) {
  StanceConfig c;
  c.min_height = 0.8;
  EXPECT_THROW(StanceSolver(model, names, kp, kd, c), ConfigError);
  c = StanceConfig{};
  c.ankle_pitch_min = -1.2;  // past the ankle's stop
  EXPECT_THROW(StanceSolver(model, names, kp, kd, c), ConfigError);
  c = StanceConfig{};
  c.kp_scale_legs = 0.0;
  EXPECT_THROW(StanceSolver(model, names, kp, kd, c), ConfigError);
  std::vector<std::string> short_names(names.begin(), names.end() - 1);
  EXPECT_THROW(StanceSolver(model, short_names, kp, kd, StanceConfig{}), ConfigError);
}

TEST_F(StanceTest, SolveDoesNotAllocateAndTakesMicroseconds) {
  StanceSolver s(model, names, kp, kd, StanceConfig{});
  s.reset(q.data(), kUpright);
  ASSERT_TRUE(solve(s, 0.76));
  long allocations = 0;
  int calls = 0;
  const auto t0 = std::chrono::steady_clock::now();
  {
    bench::AllocationCount scope;
    for (int i = 0; i < 200; ++i) {
      // Down and back up through the lean switch, with moving joints for the damping term.
      const double z = i < 100 ? 0.55 : 0.76;
      for (int k = 0; k < 29; ++k) dq[k] = 0.1 * std::sin(0.1 * i + k);
      calls += solve(s, z) ? 1 : 0;
      (void)s.pelvis_height(q.data(), kUpright);
    }
    allocations = scope.count();
  }
  const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / 200;
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(calls, 200);
  std::cout << "[ stance ] solve + pelvis_height: " << us << " us per call, " << s.stats().iterations
            << " Newton iterations in " << s.stats().calls << " calls\n";
  RecordProperty("solve_us", static_cast<int>(us));
}

// Closed loop: the scene in MuJoCo (band off, motor law of the bridge), the solver at 50 Hz
// with its gains and feed-forward, arms at the default pose with the training gains. From the
// standing keyframe down to 0.60 m, held 5 s, back to 0.76 m.
TEST_F(StanceTest, ClosedLoopHoldsSixtyCentimetres) {
  MujocoSimOptions options;
  options.scene_xml = HANDOFF_SCENE_XML;
  options.command_timeout_s = 0.0;  // lockstep
  MujocoSim sim(robot, options);
  sim.set_band(false);
  StanceSolver s(sim.model(), names, kp, kd, StanceConfig{});
  RobotState state;
  sim.state(&state);
  s.reset(state.q.data(), state.imu.quat_wxyz);
  JointCommand cmd;
  cmd.resize(29);
  const std::vector<double> pose = robot.default_pose();
  for (int i = 0; i < 29; ++i) {
    cmd.q[i] = pose[i];
    cmd.kp[i] = kp[i];
    cmd.kd[i] = kd[i];
  }
  const std::array<double, 3> start = sim.base_position();
  std::array<double, 3> peak_group{};  // legs, waist, arms: max |tau| / effort limit
  double worst_hold = 0.0, worst_est = 0.0, worst_tilt = 0.0, drift = 0.0, solve_us = 0.0;
  std::array<double, 3> hold_start{};
  int solves = 0;
  const double t_down = 1.0, t_hold = 5.0, t_up = 1.5;  // 0.157 m at 0.3 m/s: 0.53 s
  const int ticks = static_cast<int>((t_down + t_hold + t_up) * 500);
  for (int tick = 0; tick < ticks; ++tick) {
    const double t = tick * 0.002;
    sim.state(&state);
    if (tick % 10 == 0) {
      const double z = t < t_down + t_hold ? 0.60 : 0.76;
      const auto c0 = std::chrono::steady_clock::now();
      ASSERT_TRUE(s.solve(z, state.q.data(), state.dq.data(), state.imu.quat_wxyz, state.imu.gyro, cmd.q.data(),
                          cmd.kp.data(), cmd.kd.data(), cmd.tau_ff.data()))
          << "t " << t;
      solve_us += std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - c0).count();
      ++solves;
      for (int i = 0; i < 29; ++i) ASSERT_TRUE(std::isfinite(cmd.q[i]) && std::isfinite(cmd.tau_ff[i]));
    }
    cmd.tick = tick;
    sim.apply(cmd);
    sim.step();
    for (int i = 0; i < 29; ++i) {
      const int g = i < 12 ? 0 : i < 15 ? 1 : 2;
      peak_group[g] = std::max(peak_group[g], std::abs(sim.applied_torque()[i]) / robot.joints[i].effort_limit);
    }
    const std::array<double, 3> p = sim.base_position();
    const std::array<double, 4> b = sim.base_quaternion();
    if (std::abs(t - t_down) < 1e-9) hold_start = p;
    if (t > t_down && t < t_down + t_hold) {
      worst_hold = std::max(worst_hold, std::abs(p[2] - 0.60));
      drift = std::max(drift, std::hypot(p[0] - hold_start[0], p[1] - hold_start[1]));
      sim.state(&state);
      worst_est = std::max(worst_est, std::abs(s.pelvis_height(state.q.data(), state.imu.quat_wxyz) - p[2]));
    }
    worst_tilt = std::max(worst_tilt, std::acos(std::clamp(1.0 - 2.0 * (b[1] * b[1] + b[2] * b[2]), -1.0, 1.0)));
    ASSERT_GT(p[2], 0.4) << "fell at t " << t;
  }
  const std::array<double, 3> end = sim.base_position();
  EXPECT_LT(worst_hold, 0.03) << "pelvis height error during the hold";
  EXPECT_LT(drift, 0.05) << "pelvis xy drift during the hold";
  EXPECT_LT(std::hypot(end[0] - start[0], end[1] - start[1]), 0.05) << "pelvis xy displacement overall";
  EXPECT_NEAR(end[2], 0.76, 0.01) << "back at the nominal height";
  EXPECT_LT(worst_est, 0.005) << "kinematic pelvis height estimate vs the sim's";
  EXPECT_LT(worst_tilt, 0.35);  // the lean pitches the pelvis ~0.2 rad at 0.60 m
  for (int g = 0; g < 3; ++g) EXPECT_LT(peak_group[g], 0.6) << "group " << g << " near its torque limit";
  std::cout << "[ stance ] hold error " << worst_hold << " m, drift " << drift << " m, estimate error " << worst_est
            << " m, peak |tau|/limit legs " << peak_group[0] << " waist " << peak_group[1] << " arms " << peak_group[2]
            << ", solve " << solve_us / solves << " us\n";
}

}  // namespace
}  // namespace handoff
