// The compiled differential-IK arm head and its box-QP solver. The solver is checked
// against the KKT conditions (independent of how it searches); the head against forward
// kinematics (targets it must reach) and its contract (frozen joints never move, limits
// hold). Its equality with the mink reference head is checked from Python
// (tests/python/test_eval_ik_adapter.py).
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <filesystem>
#include <random>

#include "common/robot_config.hpp"
#include "ik/box_qp.hpp"
#include "ik/diff_ik_arms.hpp"

using namespace handoff;

TEST(BoxQp, SolutionsSatisfyKkt) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  BoxQp qp;
  int active = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 1 + trial % 14;
    BoxQp::Matrix A(n, n), H(n, n);
    BoxQp::Vector g(n), lb(n), ub(n), x(n);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) A(i, j) = normal(rng);
      g[i] = 3.0 * normal(rng);
      lb[i] = -uniform(rng);
      ub[i] = uniform(rng);
    }
    H = A * A.transpose();
    H.diagonal().array() += 0.1;
    ASSERT_EQ(qp.solve(H, g, lb, ub, x), BoxQp::Status::kSolved) << "trial " << trial;
    const BoxQp::Vector grad = H * x + g;
    for (int i = 0; i < n; ++i) {
      ASSERT_GE(x[i], lb[i]);
      ASSERT_LE(x[i], ub[i]);
      if (x[i] == lb[i]) {
        EXPECT_GT(grad[i], -1e-9);  // multiplier of an active lower bound >= 0
        ++active;
      } else if (x[i] == ub[i]) {
        EXPECT_LT(grad[i], 1e-9);
        ++active;
      } else {
        EXPECT_NEAR(grad[i], 0.0, 1e-9);  // stationary in the free variables
      }
    }
  }
  EXPECT_GT(active, 300);
}

TEST(BoxQp, UnconstrainedOptimumWhenInsideAndInfeasibleBox) {
  BoxQp qp;
  BoxQp::Matrix H(2, 2);
  H << 2.0, 0.5, 0.5, 1.0;
  BoxQp::Vector g(2), lb(2), ub(2), x(2);
  g << -1.0, 0.2;
  lb << -10, -10;
  ub << 10, 10;
  ASSERT_EQ(qp.solve(H, g, lb, ub, x), BoxQp::Status::kSolved);
  const BoxQp::Vector expected = H.llt().solve(-g);
  EXPECT_NEAR((x - expected).norm(), 0.0, 1e-12);
  lb << 1.0, 0.0;
  ub << 0.0, 1.0;  // lb > ub in the first variable
  x.setConstant(7.0);
  EXPECT_EQ(qp.solve(H, g, lb, ub, x), BoxQp::Status::kInfeasible);
  EXPECT_EQ(x[0], 7.0);  // untouched
}

namespace {
struct DiffIkTest : ::testing::Test {
  void SetUp() override {
    if (!std::filesystem::exists(HANDOFF_SCENE_XML)) GTEST_SKIP() << "scene not generated: " << HANDOFF_SCENE_XML;
    char error[1000] = "";
    model = mj_loadXML(HANDOFF_SCENE_XML, nullptr, error, sizeof error);
    ASSERT_NE(model, nullptr) << error;
    robot = RobotConfig::load(std::string(HANDOFF_SOURCE_DIR) + "/config/robots/g1_29dof.yaml");
    names = robot.joint_names();
    for (int i = 0; i < static_cast<int>(names.size()); ++i) {
      const auto& n = names[i];
      if (n.find("shoulder") != std::string::npos || n.find("elbow") != std::string::npos ||
          n.find("wrist") != std::string::npos) {
        arm.push_back(i);
        ready.push_back(n.find("elbow") != std::string::npos ? 1.0 : 0.0);
      }
    }
    q = robot.default_pose();
  }
  void TearDown() override {
    if (model != nullptr) mj_deleteModel(model);
  }
  // Pelvis-frame wrist positions for the given arm angles (frozen joints at q).
  std::array<std::array<double, 3>, 2> fk(const std::vector<double>& arm_q) {
    mjData* d = mj_makeData(model);
    std::copy(model->qpos0, model->qpos0 + model->nq, d->qpos);
    for (size_t i = 0; i < names.size(); ++i) d->qpos[model->jnt_qposadr[mj_name2id(model, mjOBJ_JOINT, names[i].c_str())]] = q[i];
    for (size_t k = 0; k < arm.size(); ++k) {
      d->qpos[model->jnt_qposadr[mj_name2id(model, mjOBJ_JOINT, names[arm[k]].c_str())]] = arm_q[k];
    }
    mj_kinematics(model, d);
    const int pelvis = mj_name2id(model, mjOBJ_BODY, "pelvis");
    std::array<std::array<double, 3>, 2> out{};
    const char* wrists[2] = {"left_wrist_yaw_link", "right_wrist_yaw_link"};
    for (int w = 0; w < 2; ++w) {
      const int b = mj_name2id(model, mjOBJ_BODY, wrists[w]);
      double rel[3];
      mju_sub3(rel, d->xpos + 3 * b, d->xpos + 3 * pelvis);
      mju_mulMatTVec3(out[w].data(), d->xmat + 9 * pelvis, rel);
    }
    mj_deleteData(d);
    return out;
  }
  mjModel* model = nullptr;
  RobotConfig robot;
  std::vector<std::string> names;
  std::vector<int> arm;
  std::vector<double> ready, q;
};
}  // namespace

TEST_F(DiffIkTest, ReachesForwardKinematicsTargetsAndFreezesTheRest) {
  ASSERT_EQ(arm.size(), 14u);
  DiffIkArms ik(model, names, arm, ready, DiffIkConfig{});
  std::mt19937 rng(9);
  for (int trial = 0; trial < 10; ++trial) {
    std::vector<double> arm_q(arm.size());
    for (size_t k = 0; k < arm.size(); ++k) {
      const int j = mj_name2id(model, mjOBJ_JOINT, names[arm[k]].c_str());
      const double lo = model->jnt_range[2 * j], hi = model->jnt_range[2 * j + 1];
      arm_q[k] = std::uniform_real_distribution<double>((3 * lo + hi) / 4, (lo + 3 * hi) / 4)(rng);
    }
    const auto target = fk(arm_q);
    ik.reset(q.data());
    const std::vector<double> before = ik.qpos();
    ik.set_targets(target[0].data(), target[1].data());
    std::vector<double> out;
    for (int call = 0; call < 50; ++call) out = ik.step(q.data());
    const auto e = ik.errors();
    EXPECT_LT(std::max(e[0], e[1]), 0.02) << "trial " << trial;
    const std::vector<double> after = ik.qpos();
    std::vector<bool> arm_slot(model->nq, false);
    for (int i : arm) arm_slot[model->jnt_qposadr[mj_name2id(model, mjOBJ_JOINT, names[i].c_str())]] = true;
    for (int s = 0; s < model->nq; ++s) {
      if (!arm_slot[s]) { EXPECT_EQ(after[s], before[s]) << "frozen qpos slot " << s << " moved"; }
    }
    for (size_t k = 0; k < arm.size(); ++k) {
      const int j = mj_name2id(model, mjOBJ_JOINT, names[arm[k]].c_str());
      EXPECT_GE(out[k], model->jnt_range[2 * j] - 1e-9);
      EXPECT_LE(out[k], model->jnt_range[2 * j + 1] + 1e-9);
    }
  }
  EXPECT_EQ(ik.stats().infeasible, 0);
}

TEST_F(DiffIkTest, LowPassLagsAndBadSetupIsRefused) {
  DiffIkConfig slow_config;
  slow_config.lowpass_tau_s = 0.2;
  DiffIkArms slow(model, names, arm, ready, slow_config), fast(model, names, arm, ready, DiffIkConfig{});
  const double left[3] = {0.3, 0.25, 0.1}, right[3] = {0.3, -0.25, 0.1};
  double moved[2] = {0, 0};
  DiffIkArms* heads[2] = {&slow, &fast};
  for (int h = 0; h < 2; ++h) {
    heads[h]->reset(q.data());
    heads[h]->set_targets(left, right);
    const auto out = heads[h]->step(q.data());
    for (size_t k = 0; k < out.size(); ++k) moved[h] += std::abs(out[k] - ready[k]);
  }
  EXPECT_LT(moved[0], moved[1]);
  EXPECT_GT(moved[0], 0.0);
  std::vector<int> bad = arm;
  bad[0] = 99;
  EXPECT_THROW(DiffIkArms(model, names, bad, ready, DiffIkConfig{}), std::runtime_error);
  EXPECT_THROW(DiffIkArms(model, names, arm, std::vector<double>(3, 0.0), DiffIkConfig{}), std::runtime_error);
}
