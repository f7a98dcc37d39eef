// The composite whole-body controller: its contract, the masked observation the base policy
// sees, the arms from the IK, gravity feed-forward, bad wrist targets, no allocation.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "bench/allocation_counter.hpp"
#include "common/robot_model.hpp"
#include "controller/controller.hpp"
#include "controller_fixture.hpp"
#include "test_support.hpp"
#include "wbc/composite_wbc.hpp"

namespace handoff {
namespace {

std::string wbc_yaml() { return test::source_path("config/policies/holosoma_g1_wbc.yaml"); }

// A composite contract text in a temp dir whose base points back at the shipped walker.
std::string composite_text() {
  return test::replace_once(test::read_text(wbc_yaml()), "base: holosoma_g1_walk.yaml",
                            "base: " + test::holosoma_yaml());
}

TEST(CompositeContract, LoadsAsTheBaseUnderItsOwnNameAndCommand) {
  test::ensure_site_packages();
  const PolicyContract c = PolicyContract::load(wbc_yaml());
  const PolicyContract base = PolicyContract::load(test::holosoma_yaml());
  EXPECT_TRUE(c.is_composite());
  EXPECT_EQ(c.name, "holosoma-g1-wbc");
  EXPECT_EQ(c.base_name, "holosoma-g1-walk");
  EXPECT_EQ(c.onnx_path, base.onnx_path);
  EXPECT_EQ(c.observation.total_dim(), base.observation.total_dim());
  EXPECT_EQ(c.source_path, wbc_yaml());
  EXPECT_FALSE(base.is_composite());
  const RobotConfig robot = RobotConfig::load(test::robot_yaml());
  c.validate_against(robot);
  const WbcSpec spec = WbcSpec::parse(c, robot);
  EXPECT_EQ(spec.arms.joints.size(), 14u);
  EXPECT_EQ(spec.mask.joints.size(), 14u);
  EXPECT_EQ(spec.mask.joint_pos, MaskValue::kDefault);
  EXPECT_DOUBLE_EQ(spec.arms.ik.wrist_cost, 10.0);
  EXPECT_DOUBLE_EQ(spec.arms.ik.posture_cost, 1e-4);
  EXPECT_DOUBLE_EQ(spec.arms.ik.lm_damping, 1e-3);
  EXPECT_DOUBLE_EQ(spec.arms.ik.solver_damping, 0.1);
  EXPECT_EQ(spec.arms.ik.max_iters, 30);
  EXPECT_DOUBLE_EQ(spec.arms.ik.rate_hz, 50.0);
}

TEST(CompositeContract, BadSectionsNameTheField) {
  test::ensure_site_packages();
  const RobotConfig robot = RobotConfig::load(test::robot_yaml());
  test::TempDir dir;
  auto expect_error = [&](const std::string& text, const std::string& needle) {
    const std::string path = dir.write("wbc.yaml", text);
    try {
      const PolicyContract c = PolicyContract::load(path);
      WbcSpec::parse(c, robot);
      ADD_FAILURE() << "accepted; expected an error naming " << needle;
    } catch (const ContractError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const std::string good = composite_text();
  expect_error(test::replace_once(good, "base: [^\\n]*", "base: nowhere.yaml"), "field 'base'");
  expect_error(test::replace_once(good, "kind: composite", "kind: mixture"), "field 'kind'");
  expect_error(test::replace_once(good, "  joint_vel: zero", "  joint_vel: default"), "observation_mask.joint_vel");
  expect_error(test::replace_once(good, "  root_body: pelvis", "  root_body: pelvis\n  colour: blue"), "arms.colour");
  expect_error(test::replace_once(good, "ready: \\[0.2, 0.25", "ready: [9.0, 0.25"), "arms.ready[0]");
  expect_error(test::replace_once(good, "max_iters: 30", "max_iters: 0"), "arms.ik.max_iters");
  expect_error(test::replace_once(good, "  joints: \\[left_shoulder_pitch_joint", "  joints: [left_thumb_joint"),
               "left_thumb_joint");
  // A composite of a composite is refused.
  const std::string inner = dir.write("inner.yaml", good);
  expect_error(test::replace_once(good, "base: [^\\n]*", "base: " + inner), "must be a policy");
}

class CompositeController : public test::ControllerFixture {
 protected:
  void SetUp() override {
    ControllerFixture::SetUp();
    contract = PolicyContract::load(wbc_yaml());
    config.cop_filter.enabled = false;
  }
  void run_policy_steps(int steps) {
    for (int i = 0; i < steps * 10; ++i) {
      if (i % 10 == 0) controller.set_command(command, time_ns);
      tick();
    }
  }
  CommandVector command{};
};

TEST_F(CompositeController, BasePolicyObservesTheDefaultArmPose) {
  start_and_reach_policy();
  command = contract.command.hold;
  for (int m = 15; m < 29; ++m) {
    state.q[m] += 0.4;   // arms far from the pose the walker was trained with
    state.dq[m] = 2.0;
  }
  run_policy_steps(1);
  // holosoma's observation: last_action 29, base_ang_vel 3, command 3, cos 2, then joint_pos_rel 29.
  const std::vector<float>& obs = controller.telemetry().observation;
  const int pos = 29 + 3 + 1 + 2 + 2, vel = pos + 29;
  for (int m = 15; m < 29; ++m) {
    EXPECT_FLOAT_EQ(obs[pos + m], 0.0f) << "joint_pos_rel of masked joint " << m;
    EXPECT_FLOAT_EQ(obs[vel + m], 0.0f) << "joint_vel of masked joint " << m;
  }
  EXPECT_TRUE(controller.telemetry().composite);
}

TEST_F(CompositeController, ArmsReachAnFkTargetInTheIkConfigurationAndFeedForwardGravity) {
  start_and_reach_policy();
  // A target the arm can reach: the FK of a bent-forward arm pose.
  const RobotConfig& r = robot;
  mjModel* model = load_robot_model(r);
  mjData* data = mj_makeData(model);
  std::vector<double> q = r.default_pose();
  q[15] = -0.6; q[18] = 1.0; q[22] = -0.6; q[25] = 1.0;
  for (int i = 0; i < r.num_joints(); ++i) {
    data->qpos[model->jnt_qposadr[mj_name2id(model, mjOBJ_JOINT, r.joints[i].name.c_str())]] = q[i];
  }
  mj_kinematics(model, data);
  const int pelvis = mj_name2id(model, mjOBJ_BODY, "pelvis");
  std::array<std::array<double, 3>, 2> target{};
  const char* wrists[2] = {"left_wrist_yaw_link", "right_wrist_yaw_link"};
  for (int k = 0; k < 2; ++k) {
    const int b = mj_name2id(model, mjOBJ_BODY, wrists[k]);
    double d[3], local[3];
    mju_sub3(d, data->xpos + 3 * b, data->xpos + 3 * pelvis);
    mju_mulMatTVec3(local, data->xmat + 9 * pelvis, d);
    target[k] = {local[0], local[1], local[2]};
  }
  mj_deleteData(data);
  mj_deleteModel(model);
  command = contract.command.hold;
  std::copy(target[0].begin(), target[0].end(), command.begin() + kLeftWristX);
  std::copy(target[1].begin(), target[1].end(), command.begin() + kRightWristX);
  run_policy_steps(10);
  const WbcStatus& s = controller.telemetry().wbc;
  EXPECT_LT(s.ik_error[0], 2e-3);
  EXPECT_LT(s.ik_error[1], 2e-3);
  EXPECT_EQ(s.mode, WbcMode::kLocomotion);
  // Arms forward: gravity pulls the shoulders down, the feed-forward pushes back (shoulder
  // pitch torque negative lifts the arm forward on the G1), only on the arm joints.
  const JointCommand& out = tick();
  EXPECT_LT(out.tau_ff[15], -1.0);
  EXPECT_LT(out.tau_ff[22], -1.0);
  for (int m = 0; m < 15; ++m) EXPECT_EQ(out.tau_ff[m], 0.0);
  for (int m = 15; m < 29; ++m) {
    EXPECT_GE(out.q[m], robot.joints[m].soft_pos_limit[0]);
    EXPECT_LE(out.q[m], robot.joints[m].soft_pos_limit[1]);
  }
}

TEST_F(CompositeController, FarTargetsStayFiniteInsideTheLimits) {
  start_and_reach_policy();
  command = contract.command.hold;
  for (int k = 0; k < 3; ++k) {
    command[kLeftWristX + k] = 10.0;   // clamped to the command range by the gate, still out of reach
    command[kRightWristX + k] = -10.0;
  }
  run_policy_steps(20);
  EXPECT_GT(controller.command_stats().clamped, 0);
  const JointCommand& out = tick();
  for (int m = 0; m < robot.num_joints(); ++m) {
    ASSERT_TRUE(std::isfinite(out.q[m])) << m;
    ASSERT_TRUE(std::isfinite(out.tau_ff[m])) << m;
    EXPECT_GE(out.q[m], robot.joints[m].soft_pos_limit[0] - 1e-12);
    EXPECT_LE(out.q[m], robot.joints[m].soft_pos_limit[1] + 1e-12);
  }
  EXPECT_EQ(controller.mode(), SafetyMode::kPolicy);
}

TEST_F(CompositeController, NonFiniteWristTargetKeepsTheLastOne) {
  start_and_reach_policy();
  command = contract.command.hold;
  run_policy_steps(5);
  const std::vector<double> before(tick().q.begin(), tick().q.end());
  command[kLeftWristY] = std::nan("");
  EXPECT_EQ(controller.set_command(command, time_ns), CommandStatus::kRejected);
  run_policy_steps(1);
  const JointCommand& out = tick();
  for (int m = 15; m < 29; ++m) EXPECT_NEAR(out.q[m], before[m], 1e-6) << m;
  EXPECT_GT(controller.command_stats().rejected, 0);
}

TEST_F(CompositeController, PolicyTicksAllocateNoMoreThanOnnxRuntime) {
  const long ort = test::ort_run_allocations(contract);
  start_and_reach_policy();
  command = contract.command.hold;
  command[kLeftWristX] = 0.3;  // the IK iterates every call
  command[kRightWristZ] = 0.2;
  run_policy_steps(5);
  long tracker = 0, policy_max = 0;
  for (int i = 0; i < 200; ++i) {
    bench::AllocationCount scope;
    if (i % 10 == 0) controller.set_command(command, time_ns);
    tick();
    if (controller.telemetry().policy_ran) {
      policy_max = std::max(policy_max, scope.count());
    } else {
      tracker += scope.count();
    }
  }
  EXPECT_EQ(tracker, 0);
  EXPECT_LE(policy_max, ort);
}

}  // namespace
}  // namespace handoff
