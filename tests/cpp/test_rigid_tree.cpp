// RigidTree (runtime/kinematics): poses, subtree CoMs, Jacobians and the static gravity force
// against MuJoCo's own (mj_kinematics, mj_comPos, mj_jac, mj_jacSubtreeCom, mj_rne) at random
// poses of the G1 scene, the Jacobians against finite differences too, the partial update
// against the full one, and the models it refuses.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "common/robot_config.hpp"
#include "kinematics/rigid_tree.hpp"

namespace handoff {
namespace {

struct RigidTreeTest : ::testing::Test {
  void SetUp() override {
    if (!std::filesystem::exists(HANDOFF_SCENE_XML)) GTEST_SKIP() << "scene not generated: " << HANDOFF_SCENE_XML;
    char error[1000] = "";
    model = mj_loadXML(HANDOFF_SCENE_XML, nullptr, error, sizeof error);
    ASSERT_NE(model, nullptr) << error;
    data = mj_makeData(model);
  }
  void TearDown() override {
    if (data != nullptr) mj_deleteData(data);
    if (model != nullptr) mj_deleteModel(model);
  }
  // A random pose of the robot in data->qpos: root anywhere near the origin, any orientation,
  // hinges uniform in their ranges.
  void random_pose(std::mt19937& rng) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    mj_resetData(model, data);
    const int a = model->jnt_qposadr[0];
    for (int k = 0; k < 3; ++k) data->qpos[a + k] = 0.5 * u(rng);
    double quat[4] = {u(rng), u(rng), u(rng), u(rng)};
    mju_normalize4(quat);
    for (int k = 0; k < 4; ++k) data->qpos[a + 3 + k] = quat[k];
    for (int j = 1; j < model->njnt; ++j) {
      if (model->jnt_type[j] != mjJNT_HINGE || model->jnt_bodyid[j] < tree_root()) continue;
      const double lo = model->jnt_limited[j] ? model->jnt_range[2 * j] : -3.0;
      const double hi = model->jnt_limited[j] ? model->jnt_range[2 * j + 1] : 3.0;
      data->qpos[model->jnt_qposadr[j]] = lo + 0.5 * (u(rng) + 1.0) * (hi - lo);
    }
  }
  int tree_root() const { return model->jnt_bodyid[0]; }
  // The root's pose as RigidTree takes it.
  void root_pose(const double* qpos, Eigen::Vector3d* p, Eigen::Matrix3d* R) const {
    const int a = model->jnt_qposadr[0];
    *p = Eigen::Vector3d(qpos + a);
    double quat[4] = {qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]};
    mju_normalize4(quat);
    double m[9];
    mju_quat2Mat(m, quat);
    *R << m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8];
  }
  void forward(RigidTree& tree, const double* qpos) const {
    Eigen::Vector3d p;
    Eigen::Matrix3d R;
    root_pose(qpos, &p, &R);
    tree.forward(p, R, qpos);
  }
  int body(const char* name) const { return mj_name2id(model, mjOBJ_BODY, name); }

  mjModel* model = nullptr;
  mjData* data = nullptr;
};

Eigen::Vector3d v3(const double* v) { return Eigen::Vector3d(v[0], v[1], v[2]); }

TEST_F(RigidTreeTest, PosesAndSubtreeComsAreMujocos) {
  RigidTree tree(model);
  std::mt19937 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    random_pose(rng);
    mj_kinematics(model, data);
    mj_comPos(model, data);
    forward(tree, data->qpos);
    tree.subtree_com(tree.root());
    for (int b = tree.root(); b < tree.subtree_end(tree.root()); ++b) {
      EXPECT_LT((tree.pos(b) - v3(data->xpos + 3 * b)).norm(), 1e-12) << "body " << b;
      EXPECT_LT((tree.com(b) - v3(data->xipos + 3 * b)).norm(), 1e-12) << "body " << b;
      EXPECT_LT((tree.subtree_com_of(b) - v3(data->subtree_com + 3 * b)).norm(), 1e-12) << "body " << b;
      for (int k = 0; k < 9; ++k) EXPECT_NEAR(tree.rot(b)(k / 3, k % 3), data->xmat[9 * b + k], 1e-12) << "body " << b;
      if (tree.dof(b) >= 0) {
        const int j = model->body_jntadr[b];
        EXPECT_LT((tree.anchor(b) - v3(data->xanchor + 3 * j)).norm(), 1e-12) << "body " << b;
        EXPECT_LT((tree.axis(b) - v3(data->xaxis + 3 * j)).norm(), 1e-12) << "body " << b;
      }
    }
  }
}

TEST_F(RigidTreeTest, JacobiansAndGravityAreMujocos) {
  RigidTree tree(model);
  const int nv = model->nv;
  std::vector<double> jp(3 * nv), jr(3 * nv), mp(3 * nv), mr(3 * nv), qfrc(nv), bias(nv);
  std::mt19937 rng(11);
  const std::vector<int> bodies = {tree.root(), body("left_ankle_roll_link"), body("right_wrist_yaw_link"),
                                   body("torso_link")};
  for (int trial = 0; trial < 10; ++trial) {
    random_pose(rng);
    mju_zero(data->qvel, nv);
    mj_kinematics(model, data);
    mj_comPos(model, data);
    forward(tree, data->qpos);
    tree.subtree_com(tree.root());
    for (int b : bodies) {
      ASSERT_GE(b, 0);
      const Eigen::Vector3d point = tree.pos(b) + tree.rot(b) * Eigen::Vector3d(0.03, -0.02, 0.05);
      tree.jacobian(b, point, jp.data(), jr.data());
      mj_jac(model, data, mp.data(), mr.data(), point.data(), b);
      for (int k = 0; k < 3 * nv; ++k) {
        EXPECT_NEAR(jp[k], mp[k], 1e-12) << "body " << b << " entry " << k;
        EXPECT_NEAR(jr[k], mr[k], 1e-12) << "body " << b << " entry " << k;
      }
    }
    tree.com_jacobian(jp.data());
    mj_jacSubtreeCom(model, data, mp.data(), tree.root());
    for (int k = 0; k < 3 * nv; ++k) EXPECT_NEAR(jp[k], mp[k], 1e-12) << "CoM entry " << k;
    std::fill(qfrc.begin(), qfrc.end(), 0.0);
    tree.gravity_bias(qfrc.data());
    mj_rne(model, data, 0, bias.data());
    for (int d = 0; d < nv; ++d) EXPECT_NEAR(qfrc[d], bias[d], 1e-9) << "dof " << d;
  }
}

TEST_F(RigidTreeTest, JacobiansMatchFiniteDifferences) {
  RigidTree tree(model);
  const int nv = model->nv;
  std::vector<double> jp(3 * nv), jr(3 * nv), jc(3 * nv), qvel(nv, 0.0), qpos(model->nq);
  std::mt19937 rng(3);
  random_pose(rng);
  forward(tree, data->qpos);
  tree.subtree_com(tree.root());
  const int b = body("left_wrist_yaw_link");
  const Eigen::Vector3d local(0.02, 0.01, -0.03);
  const Eigen::Vector3d point = tree.pos(b) + tree.rot(b) * local;
  const Eigen::Matrix3d R0 = tree.rot(b);
  const Eigen::Vector3d com0 = tree.subtree_com_of(tree.root());
  tree.jacobian(b, point, jp.data(), jr.data());
  tree.com_jacobian(jc.data());
  const double h = 1e-6;
  for (int d = 0; d < nv; ++d) {
    std::copy(data->qpos, data->qpos + model->nq, qpos.begin());
    qvel[d] = 1.0;
    mj_integratePos(model, qpos.data(), qvel.data(), h);
    qvel[d] = 0.0;
    forward(tree, qpos.data());
    tree.subtree_com(tree.root());
    const Eigen::Vector3d dp = (tree.pos(b) + tree.rot(b) * local - point) / h;
    const Eigen::Matrix3d dR = (tree.rot(b) - R0) / h * R0.transpose();  // [w]
    const Eigen::Vector3d w(0.5 * (dR(2, 1) - dR(1, 2)), 0.5 * (dR(0, 2) - dR(2, 0)), 0.5 * (dR(1, 0) - dR(0, 1)));
    const Eigen::Vector3d dc = (tree.subtree_com_of(tree.root()) - com0) / h;
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(jp[a * nv + d], dp[a], 1e-5) << "point, dof " << d;
      EXPECT_NEAR(jr[a * nv + d], w[a], 1e-5) << "rotation, dof " << d;
      EXPECT_NEAR(jc[a * nv + d], dc[a], 1e-5) << "CoM, dof " << d;
    }
  }
}

TEST_F(RigidTreeTest, ASubtreeUpdateEqualsTheFullOne) {
  RigidTree full(model), part(model);
  std::mt19937 rng(5);
  random_pose(rng);
  forward(part, data->qpos);
  // New root pose and new left-leg angles: set_root + the leg's subtree must give the leg
  // what a full pass gives.
  random_pose(rng);
  forward(full, data->qpos);
  Eigen::Vector3d p;
  Eigen::Matrix3d R;
  root_pose(data->qpos, &p, &R);
  part.set_root(p, R);
  const int hip = body("left_hip_pitch_link");
  ASSERT_GE(hip, 0);
  part.forward_subtree(hip, data->qpos);
  part.subtree_com(hip);
  full.subtree_com(full.root());
  for (int b = hip; b < part.subtree_end(hip); ++b) {
    EXPECT_LT((part.pos(b) - full.pos(b)).norm(), 1e-15) << "body " << b;
    EXPECT_LT((part.subtree_com_of(b) - full.subtree_com_of(b)).norm(), 1e-15) << "body " << b;
  }
  EXPECT_GT(part.subtree_end(hip) - hip, 5);  // hip pitch .. ankle roll
}

// A copy shares the constant description and owns its pose: posing one leaves the other as
// it was, and both pose exactly as a tree built from the model.
TEST_F(RigidTreeTest, ACopySharesTheModelAndOwnsItsPose) {
  RigidTree own(model), first(model);
  std::mt19937 rng(9);
  random_pose(rng);
  forward(first, data->qpos);
  forward(own, data->qpos);
  RigidTree copy(first);
  EXPECT_EQ(copy.model(), model);
  random_pose(rng);
  forward(copy, data->qpos);
  RigidTree fresh(model);
  forward(fresh, data->qpos);
  for (int b = own.root(); b < own.subtree_end(own.root()); ++b) {
    EXPECT_EQ(first.pos(b), own.pos(b)) << "the original keeps its pose, body " << b;
    EXPECT_EQ(first.rot(b), own.rot(b)) << "body " << b;
    EXPECT_EQ(copy.pos(b), fresh.pos(b)) << "the copy poses as a new tree, body " << b;
    EXPECT_EQ(copy.subtree_com_of(b), fresh.subtree_com_of(b)) << "body " << b;
  }
}

TEST(RigidTreeModels, OffCentreHingesAndReferenceAnglesAreMujocos) {
  // Joint anchors off the body origin, oblique axes, non-zero reference angles (qpos0) and a
  // welded body: the parts of MuJoCo's convention the G1 model does not exercise.
  const std::string path = (std::filesystem::temp_directory_path() / "rigid_tree_offcentre.xml").string();
  std::ofstream(path) << "<mujoco><worldbody><body name='root' pos='0 0 1'><freejoint/><geom size='0.1' mass='2'/>"
                         "<body name='a' pos='0.1 0.2 -0.1' quat='0.9 0.1 0.3 0.2'>"
                         "<joint axis='0 1 1' pos='0.05 0 0.02' ref='0.3'/><geom size='0.05' pos='0.1 0 0' mass='1'/>"
                         "<body name='b' pos='0.2 0 0'><geom size='0.05' pos='0 0.1 0' mass='0.5'/>"
                         "<body name='c' pos='0 0.1 0.1'><joint axis='1 0.2 0' pos='0 -0.03 0' ref='-0.4'/>"
                         "<geom size='0.02' pos='0 0 0.1' mass='0.3'/></body></body></body></body></worldbody></mujoco>";
  char error[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, error, sizeof error);
  ASSERT_NE(m, nullptr) << error;
  mjData* d = mj_makeData(m);
  RigidTree tree(m);
  const double q[9] = {0.1, -0.2, 1.1, 0.8, 0.2, -0.3, 0.4, 1.2, -0.7};
  std::copy(q, q + 9, d->qpos);
  mju_normalize4(d->qpos + 3);
  mj_kinematics(m, d);
  mj_comPos(m, d);
  double R[9];
  mju_quat2Mat(R, d->qpos + 3);
  Eigen::Matrix3d Rr;
  Rr << R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8];
  tree.forward(Eigen::Vector3d(d->qpos), Rr, d->qpos);
  tree.subtree_com(tree.root());
  for (int b = 1; b < m->nbody; ++b) {
    EXPECT_LT((tree.pos(b) - v3(d->xpos + 3 * b)).norm(), 1e-12) << "body " << b;
    EXPECT_LT((tree.subtree_com_of(b) - v3(d->subtree_com + 3 * b)).norm(), 1e-12) << "body " << b;
  }
  std::vector<double> jp(3 * m->nv), mp(3 * m->nv), qfrc(m->nv), bias(m->nv);
  const Eigen::Vector3d point(0.3, 0.1, 0.9);
  tree.jacobian(3, point, jp.data(), nullptr);
  mj_jac(m, d, mp.data(), nullptr, point.data(), 3);
  for (int k = 0; k < 3 * m->nv; ++k) EXPECT_NEAR(jp[k], mp[k], 1e-12) << "entry " << k;
  tree.gravity_bias(qfrc.data());
  mj_rne(m, d, 0, bias.data());
  for (int k = 0; k < m->nv; ++k) EXPECT_NEAR(qfrc[k], bias[k], 1e-12) << "dof " << k;
  mj_deleteData(d);
  mj_deleteModel(m);
  std::remove(path.c_str());
}

std::string write_model(const std::string& name, const std::string& body) {
  const std::string path = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(path) << "<mujoco><worldbody><body name='root'><freejoint/><geom size='0.1' mass='1'/>" << body
                      << "</body></worldbody></mujoco>";
  return path;
}

TEST(RigidTreeModels, RefusesWhatItCannotRepresent) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"ball", "<body name='b'><joint type='ball'/><geom size='0.1' mass='1'/></body>"},
      {"two joints", "<body name='b'><joint axis='1 0 0'/><joint axis='0 1 0'/><geom size='0.1' mass='1'/></body>"},
      {"gravcomp", "<body name='b' gravcomp='1'><joint axis='1 0 0'/><geom size='0.1' mass='1'/></body>"},
  };
  for (const auto& [what, body] : cases) {
    const std::string path = write_model("rigid_tree_" + std::to_string(std::hash<std::string>{}(what)) + ".xml", body);
    char error[1000] = "";
    mjModel* m = mj_loadXML(path.c_str(), nullptr, error, sizeof error);
    ASSERT_NE(m, nullptr) << what << ": " << error;
    EXPECT_THROW(RigidTree tree(m), ConfigError) << what;
    mj_deleteModel(m);
    std::remove(path.c_str());
  }
  EXPECT_THROW(RigidTree tree(nullptr), ConfigError);
}

}  // namespace
}  // namespace handoff
