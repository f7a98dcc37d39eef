// MujocoSim on the scene CMake generates at build time (HANDOFF_SCENE_XML, from
// python -m handoff_tools.sim.scene): joint mapping, the motor law, damping on
// command loss, the band, pushes and physics rates.
#include <gtest/gtest.h>

#include <cmath>

#include "common/robot_config.hpp"
#include "sim_bridge/mujoco_sim.hpp"

namespace handoff {
namespace {

RobotConfig load_robot() { return RobotConfig::load(std::string(HANDOFF_SOURCE_DIR) + "/config/robots/g1_29dof.yaml"); }

MujocoSimOptions options_for(double physics_hz = 500.0) {
  MujocoSimOptions options;
  options.scene_xml = HANDOFF_SCENE_XML;
  options.physics_rate_hz = physics_hz;
  return options;
}

JointCommand hold_default(const RobotConfig& robot, int64_t tick) {
  JointCommand command;
  command.resize(robot.num_joints());
  command.tick = tick;
  for (int i = 0; i < robot.num_joints(); ++i) {
    command.q[i] = robot.joints[i].default_pos;
    command.kp[i] = robot.joints[i].kp;
    command.kd[i] = robot.joints[i].kd;
  }
  return command;
}

double tilt_of(const std::array<double, 4>& q) {
  // Angle between the body z axis and world up: R_zz = 1 - 2(x^2 + y^2).
  const double zz = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]);
  return std::acos(std::clamp(zz, -1.0, 1.0));
}

class MujocoSimTest : public ::testing::Test {
 protected:
  RobotConfig robot = load_robot();
};

TEST_F(MujocoSimTest, LoadsAndMapsJointsInMotorOrder) {
  MujocoSim sim(robot, options_for());
  ASSERT_EQ(sim.num_joints(), 29);
  for (int i = 0; i < sim.num_joints(); ++i) {
    EXPECT_EQ(std::string(mj_id2name(sim.model(), mjOBJ_JOINT, sim.joint_ids()[i])), robot.joints[i].name);
    // The scene's motors are in motor order too, and clamp at the effort limit.
    EXPECT_EQ(sim.model()->actuator_trnid[2 * i], sim.joint_ids()[i]);
    EXPECT_DOUBLE_EQ(sim.model()->actuator_ctrlrange[2 * i + 1], robot.joints[i].effort_limit);
  }
  RobotState state;
  sim.state(&state);
  EXPECT_EQ(state.tick, 0);
  EXPECT_NEAR(sim.base_position()[2], robot.default_root_height, 1e-9);
  for (int i = 0; i < sim.num_joints(); ++i) EXPECT_NEAR(state.q[i], robot.joints[i].default_pos, 1e-9);
  EXPECT_NEAR(state.imu.quat_wxyz[0], 1.0, 1e-9);
  // Payload on (the YAML's default): 33.34 kg robot + 2.3 kg.
  EXPECT_NEAR(sim.model()->body_subtreemass[0], 33.341142 + 2.3, 1e-6);
}

TEST_F(MujocoSimTest, MotorLawSignAndEffortClamp) {
  MujocoSim sim(robot, options_for());
  RobotState state;
  sim.state(&state);
  JointCommand command;
  command.resize(29);
  // Joint 0: target above the current position -> positive torque kp * error.
  command.q = state.q;
  command.q[0] = state.q[0] + 0.1;
  command.kp[0] = 50.0;
  // Joint 3: velocity target above zero -> positive torque kd * dq*.
  command.dq[3] = 2.0;
  command.kd[3] = 3.0;
  // Joint 6: a huge gain -> clamped at -effort.
  command.q[6] = state.q[6] - 1.0;
  command.kp[6] = 1e5;
  // Joint 10: feed-forward only, beyond the limit.
  command.tau_ff[10] = 1e4;
  sim.apply(command);
  sim.step();
  const auto& tau = sim.applied_torque();
  EXPECT_NEAR(tau[0], 50.0 * 0.1, 1e-9);  // first substep acts on the initial state
  EXPECT_NEAR(tau[3], 3.0 * 2.0, 1e-9);
  EXPECT_DOUBLE_EQ(tau[6], -robot.joints[6].effort_limit);
  EXPECT_DOUBLE_EQ(tau[10], robot.joints[10].effort_limit);
  sim.state(&state);
  EXPECT_DOUBLE_EQ(state.tau[6], -robot.joints[6].effort_limit);
  EXPECT_EQ(state.tick, 1);
  EXPECT_EQ(state.time_ns, 2'000'000);
}

TEST_F(MujocoSimTest, DampsWhenCommandsStop) {
  MujocoSimOptions options = options_for();
  options.command_timeout_s = 0.05;
  MujocoSim sim(robot, options);
  EXPECT_TRUE(sim.command_timed_out());  // nothing received yet
  sim.apply(hold_default(robot, 0));
  for (int k = 0; k < 20; ++k) sim.step();  // 40 ms
  EXPECT_FALSE(sim.command_timed_out());
  for (int k = 0; k < 10; ++k) sim.step();  // 60 ms without a new command
  EXPECT_TRUE(sim.command_timed_out());
  // Damping: tau = -kd dq (kp = 0) with the velocities the last substep saw. Check
  // by stepping once more and comparing against the pre-step velocities.
  RobotState before;
  sim.state(&before);
  sim.step();
  for (int i = 0; i < 29; ++i) {
    const double expected = std::clamp(-robot.joints[i].kd * before.dq[i], -robot.joints[i].effort_limit,
                                       robot.joints[i].effort_limit);
    EXPECT_NEAR(sim.applied_torque()[i], expected, 1e-9) << robot.joints[i].name;
  }
  // A new command restores the PD law.
  sim.apply(hold_default(robot, sim.tick()));
  EXPECT_FALSE(sim.command_timed_out());
}

TEST_F(MujocoSimTest, HoldsTheDefaultPoseOnTheBandForOneSecond) {
  MujocoSim sim(robot, options_for());
  sim.set_band(true);
  for (int k = 0; k < 500; ++k) {
    sim.apply(hold_default(robot, sim.tick()));
    sim.step();
  }
  const auto pos = sim.base_position();
  EXPECT_GT(pos[2], 0.70);
  EXPECT_LT(std::hypot(pos[0], pos[1]), 0.10);  // the band holds position, not attitude: some lean
  EXPECT_LT(tilt_of(sim.base_quaternion()), 0.1);
  RobotState state;
  sim.state(&state);
  // Standing still: the accelerometer reads about g (specific force, up in the IMU frame).
  const double accel = std::sqrt(state.imu.accel[0] * state.imu.accel[0] + state.imu.accel[1] * state.imu.accel[1] +
                                 state.imu.accel[2] * state.imu.accel[2]);
  EXPECT_NEAR(accel, 9.81, 0.5);
  EXPECT_GT(state.imu.accel[2], 9.0);
  EXPECT_NEAR(std::abs(state.imu.quat_wxyz[0]), 1.0, 0.01);
}

TEST_F(MujocoSimTest, WithoutTheBandTheDefaultPoseAloneFalls) {
  // Why the band exists: the policies' low PD gains do not balance the robot by themselves.
  MujocoSim sim(robot, options_for());
  for (int k = 0; k < 1500; ++k) {
    sim.apply(hold_default(robot, sim.tick()));
    sim.step();
  }
  EXPECT_LT(sim.base_position()[2], 0.5);
}

TEST_F(MujocoSimTest, PushMovesThePelvisAndEnds) {
  MujocoSim sim(robot, options_for());
  sim.set_band(true);
  for (int k = 0; k < 100; ++k) {
    sim.apply(hold_default(robot, sim.tick()));
    sim.step();
  }
  sim.push({150.0, 0.0, 0.0}, 0.1);
  double max_vx = 0.0;
  for (int k = 0; k < 50; ++k) {
    sim.apply(hold_default(robot, sim.tick()));
    sim.step();
    max_vx = std::max(max_vx, sim.base_linear_velocity()[0]);
  }
  EXPECT_GT(max_vx, 0.05);
  // After the push's 0.1 s and with the band off, nothing acts on the pelvis.
  sim.set_band(false);
  sim.step();
  const double* force = sim.data()->xfrc_applied + 6 * mj_name2id(sim.model(), mjOBJ_BODY, "pelvis");
  for (int k = 0; k < 6; ++k) EXPECT_EQ(force[k], 0.0);
}

TEST_F(MujocoSimTest, OneKilohertzPhysicsRunsTwoSubstepsPerTick) {
  MujocoSim sim(robot, options_for(1000.0));
  EXPECT_EQ(sim.substeps(), 2);
  sim.set_band(true);
  for (int k = 0; k < 250; ++k) {
    sim.apply(hold_default(robot, sim.tick()));
    sim.step();
  }
  EXPECT_NEAR(sim.time(), 0.5, 1e-9);
  EXPECT_EQ(sim.time_ns(), 500'000'000);
  EXPECT_GT(sim.base_position()[2], 0.70);
  EXPECT_THROW(MujocoSim(robot, options_for(750.0)), SimError);  // not a multiple of 500 Hz
  EXPECT_THROW(MujocoSim(robot, options_for(2000.0)), SimError);
}

TEST_F(MujocoSimTest, ResetReturnsToTheKeyframeAndKeepsTicking) {
  MujocoSim sim(robot, options_for());
  for (int k = 0; k < 200; ++k) sim.step();  // damping only: the robot sags
  const int64_t tick = sim.tick();
  sim.reset(0.05);
  EXPECT_NEAR(sim.base_position()[2], robot.default_root_height + 0.05, 1e-9);
  EXPECT_EQ(sim.tick(), tick);
  EXPECT_NEAR(sim.time(), 0.0, 1e-12);
}

TEST_F(MujocoSimTest, LockstepIsDeterministic) {
  auto run = [&]() {
    MujocoSim sim(robot, options_for());
    sim.set_band(true);
    for (int k = 0; k < 300; ++k) {
      JointCommand command = hold_default(robot, sim.tick());
      command.q[0] += 0.2 * std::sin(0.05 * k);
      sim.apply(command);
      sim.step();
    }
    RobotState state;
    sim.state(&state);
    return state.q;
  };
  EXPECT_EQ(run(), run());
}

TEST_F(MujocoSimTest, MissingSceneOrWrongSizesAreErrors) {
  MujocoSimOptions options = options_for();
  options.scene_xml = "/nonexistent/scene.xml";
  EXPECT_THROW(MujocoSim(robot, options), SimError);
  MujocoSim sim(robot, options_for());
  JointCommand command;
  command.resize(23);
  EXPECT_THROW(sim.apply(command), SimError);
}

}  // namespace
}  // namespace handoff
