// Deploy-time CoP filter: identity when safe, never lowers the predicted margin, and the
// contact-consistent CoM Jacobian against MuJoCo finite differences (independent of the
// filter's own Jacobian code: it integrates qpos and re-reads subtree_com).
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <filesystem>
#include <random>

#include "common/robot_config.hpp"
#include "filter/cop_filter.hpp"

using namespace handoff;

namespace {
std::string g1_xml() { return std::string(HANDOFF_SITE_PACKAGES) + "/mjlab/asset_zoo/robots/unitree_g1/xmls/g1.xml"; }

struct CopFilterTest : ::testing::Test {
  void SetUp() override {
    if (!std::filesystem::exists(g1_xml())) GTEST_SKIP() << "mjlab not installed: " << g1_xml();
    robot = RobotConfig::load(std::string(HANDOFF_SOURCE_DIR) + "/config/robots/g1_29dof.yaml");
    filter.configure(g1_xml(), robot.joint_names(), CopFilterConfig{});
    q = robot.default_pose();
  }
  RobotConfig robot;
  CopFilter filter;
  std::vector<double> q;
  std::array<double, 4> quat{1, 0, 0, 0};
  std::array<double, 3> gyro{0, 0, 0};
};
}  // namespace

TEST_F(CopFilterTest, IdentityWhenSafe) {
  std::vector<double> target = q, dq(29, 0.0);
  target[20] += 0.05;  // an arm joint
  const auto expected = target;
  const auto& r = filter.apply(q.data(), dq.data(), quat, gyro, target.data());
  EXPECT_EQ(r.gate, CopGate::kActive);
  EXPECT_GT(r.h, 0.02);
  EXPECT_FALSE(r.corrected);
  EXPECT_EQ(target, expected);
}

TEST_F(CopFilterTest, NeverLowersPredictedMarginAndCorrectsTowardsTarget) {
  std::mt19937 gen(7);
  std::normal_distribution<double> n(0.0, 0.04);
  std::vector<double> dq(29, 0.0);
  int corrected = 0;
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<double> target = q;
    for (auto& t : target) t += n(gen);
    const auto& r = filter.apply(q.data(), dq.data(), quat, gyro, target.data());
    EXPECT_GE(r.h_pred, r.h_pred_raw - 1e-12);
    if (r.corrected) {
      ++corrected;
      EXPECT_GE(r.h_pred, std::min(r.h_pred_raw + 1e-9, 0.02 - 1e-9));
    }
  }
  EXPECT_GT(corrected, 0);
}

TEST_F(CopFilterTest, ContactConsistentJacobianMatchesFiniteDifferences) {
  mjModel* m = mj_loadXML(g1_xml().c_str(), nullptr, nullptr, 0);
  ASSERT_NE(m, nullptr);
  mjData* d = mj_makeData(m);
  std::mt19937 gen(3);
  std::normal_distribution<double> n(0.0, 0.2);
  for (auto& v : q) v += n(gen);
  filter.evaluate(q.data(), quat);
  const Eigen::Vector3d com0 = filter.com();
  // Velocity: joint rates qdot + the base twist the filter's least-squares elimination
  // implies, rebuilt here from the feet Jacobians of MuJoCo directly.
  Eigen::Matrix<double, 29, 1> qdot;
  for (int i = 0; i < 29; ++i) qdot[i] = n(gen);
  const Eigen::Vector3d predicted = filter.contact_consistent_jacobian() * qdot;
  auto com_at = [&](double eps) {
    for (int i = 0; i < 3; ++i) d->qpos[i] = 0;
    for (int i = 0; i < 4; ++i) d->qpos[3 + i] = quat[i];
    for (int i = 0; i < 29; ++i) d->qpos[7 + i] = q[i];  // g1.xml joint order = motor order
    mj_kinematics(m, d);
    mj_comPos(m, d);
    std::vector<double> jp(3 * m->nv), jr(3 * m->nv);
    Eigen::Matrix<double, 12, 6> Jb;
    Eigen::Matrix<double, 12, 29> Jj;
    const char* feet[2] = {"left_ankle_roll_link", "right_ankle_roll_link"};
    for (int k = 0; k < 2; ++k) {
      const int b = mj_name2id(m, mjOBJ_BODY, feet[k]);
      mj_jac(m, d, jp.data(), jr.data(), d->xpos + 3 * b, b);
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 35; ++c) {
          (c < 6 ? Jb(6 * k + r, c) : Jj(6 * k + r, c - 6)) = jp[r * m->nv + c];
          (c < 6 ? Jb(6 * k + 3 + r, c) : Jj(6 * k + 3 + r, c - 6)) = jr[r * m->nv + c];
        }
      }
    }
    const Eigen::Matrix<double, 6, 1> vb = -Jb.completeOrthogonalDecomposition().solve(Jj * qdot);
    std::vector<double> v(m->nv);
    for (int i = 0; i < 6; ++i) v[i] = vb[i];
    for (int i = 0; i < 29; ++i) v[6 + i] = qdot[i];
    mj_integratePos(m, d->qpos, v.data(), eps);
    mj_kinematics(m, d);
    mj_comPos(m, d);
    return Eigen::Vector3d(d->subtree_com[3], d->subtree_com[4], d->subtree_com[5]);
  };
  const double eps = 1e-6;
  const Eigen::Vector3d fd = (com_at(eps) - com_at(-eps)) / (2 * eps);
  EXPECT_LT((fd - predicted).norm(), 1e-6) << fd.transpose() << " vs " << predicted.transpose();
  EXPECT_NEAR((com_at(0.0) - com0).norm(), 0.0, 1e-12);
  mj_deleteData(d);
  mj_deleteModel(m);
}
