#include <cmath>
#include <numbers>

#include "observation/observation_builder.hpp"
#include "test_support.hpp"

namespace handoff {
namespace {

constexpr double kPi = std::numbers::pi;

// Independent check: rotate world gravity into the body frame with an explicit
// rotation matrix built from axis-angle (Rodrigues), g_body = R^T g_world.
std::array<double, 3> gravity_by_rodrigues(const std::array<double, 3>& axis, double angle) {
  const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  const double x = axis[0] / n, y = axis[1] / n, z = axis[2] / n, c = std::cos(angle), s = std::sin(angle), t = 1 - c;
  const double R[3][3] = {{t * x * x + c, t * x * y - s * z, t * x * z + s * y},
                          {t * x * y + s * z, t * y * y + c, t * y * z - s * x},
                          {t * x * z - s * y, t * y * z + s * x, t * z * z + c}};
  const double g[3] = {0, 0, -1};
  std::array<double, 3> out{};
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) out[i] += R[k][i] * g[k];
  }
  return out;
}

std::array<double, 4> quat_from_axis_angle(const std::array<double, 3>& axis, double angle) {
  const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  const double s = std::sin(angle / 2) / n;
  return {std::cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s};
}

TEST(ObservationTerms, ProjectedGravityMatchesRotationMatrix) {
  EXPECT_NEAR(projected_gravity({1, 0, 0, 0})[2], -1.0, 1e-15);
  // Pitch forward by 90 deg about y: gravity points along +x... in the body frame x_b = R^T (0,0,-1).
  const auto pitched = projected_gravity(quat_from_axis_angle({0, 1, 0}, kPi / 2));
  EXPECT_NEAR(pitched[0], 1.0, 1e-12);
  EXPECT_NEAR(pitched[2], 0.0, 1e-12);
  for (const auto& [axis, angle] : std::vector<std::pair<std::array<double, 3>, double>>{
           {{1, 0, 0}, 0.3}, {{0.2, -0.7, 0.4}, 1.1}, {{-1, 2, 3}, -2.5}, {{0, 0, 1}, 1.0}}) {
    const auto expected = gravity_by_rodrigues(axis, angle);
    auto quat = quat_from_axis_angle(axis, angle);
    for (double& v : quat) v *= 1.01;  // slightly non-unit, as from a sensor
    const auto got = projected_gravity(quat);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(got[i], expected[i], 1e-12) << i;
  }
  EXPECT_NEAR(tilt_angle(quat_from_axis_angle({1, 1, 0}, 0.7)), 0.7, 1e-12);
  EXPECT_NEAR(tilt_angle(quat_from_axis_angle({0, 0, 1}, 2.0)), 0.0, 1e-7);  // yaw is not tilt
}

// A hand-made 2-term contract: command_ang_vel (1) and gait_phase_sin (2) -> frame 3.
PolicyContract two_term_contract(const RobotConfig& robot, HistoryLayout layout, int history) {
  PolicyContract c;
  c.robot = robot.name;
  c.source_path = "two_term";
  c.joint_names = robot.joint_names();
  c.default_joint_pos = robot.default_pose();
  c.action_scale = {0.25};
  c.action_offset = c.default_joint_pos;
  for (const JointSpec& j : robot.joints) {
    c.kp.push_back(j.kp);
    c.kd.push_back(j.kd);
  }
  c.observation.history_length = history;
  c.observation.history_layout = layout;
  c.observation.terms = {{"command_ang_vel", 1, {2.0}, 0.0}, {"base_ang_vel", 3, {1.0, 10.0, 100.0}, 5.0}};
  c.input_shape = {1, 4 * history};
  c.output_shape = {1, 29};
  return c;
}

class ObservationBuilderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    robot = RobotConfig::load(test::robot_yaml());
    state = test::standing_state(robot);
    command = CommandVector{};
  }
  // Frame k: wz = k, gyro = (k, 0.1k, 0.01k) -> scaled/clipped frame (2k, m, m, m), m = min(k, 5).
  void set_frame_inputs(int k) {
    command[kWz] = k;
    state.imu.gyro = {double(k), 0.1 * k, 0.01 * k};
  }
  RobotConfig robot;
  RobotState state;
  CommandVector command{};
};

TEST_F(ObservationBuilderTest, TermMajorHistoryOldestFirstZeroFilled) {
  ObservationBuilder builder;
  builder.configure(robot, two_term_contract(robot, HistoryLayout::kTermMajor, 3));
  EXPECT_EQ(builder.frame_dim(), 4);
  EXPECT_EQ(builder.total_dim(), 12);
  set_frame_inputs(1);
  std::vector<float> obs = builder.build(state, command, nullptr);
  // Zero-filled past (holosoma), newest last: t0 = [0, 0, 2], t1 = [0,0,0 | 0,0,0 | 1, 1, 1].
  EXPECT_EQ(obs, (std::vector<float>{0, 0, 2, 0, 0, 0, 0, 0, 0, 1, 1, 1}));
  set_frame_inputs(2);
  builder.build(state, command, nullptr);
  set_frame_inputs(7);
  obs = builder.build(state, command, nullptr);
  EXPECT_EQ(obs, (std::vector<float>{2, 4, 14, 1, 1, 1, 2, 2, 2, 5, 5, 5}));
  set_frame_inputs(3);
  obs = builder.build(state, command, nullptr);  // frame 1 falls out
  EXPECT_EQ(obs, (std::vector<float>{4, 14, 6, 2, 2, 2, 5, 5, 5, 3, 3, 3}));
  builder.reset();
  set_frame_inputs(1);
  obs = builder.build(state, command, nullptr);
  EXPECT_EQ(obs, (std::vector<float>{0, 0, 2, 0, 0, 0, 0, 0, 0, 1, 1, 1}));
}

TEST_F(ObservationBuilderTest, FirstFrameFillRepeatsTheFirstFrameUntilFull) {
  PolicyContract contract = two_term_contract(robot, HistoryLayout::kFrameMajor, 3);
  contract.observation.history_fill = HistoryFill::kFirstFrame;  // mjlab's convention
  ObservationBuilder builder;
  builder.configure(robot, contract);
  set_frame_inputs(1);
  EXPECT_EQ(builder.build(state, command, nullptr), (std::vector<float>{2, 1, 1, 1, 2, 1, 1, 1, 2, 1, 1, 1}));
  set_frame_inputs(7);
  EXPECT_EQ(builder.build(state, command, nullptr), (std::vector<float>{2, 1, 1, 1, 2, 1, 1, 1, 14, 5, 5, 5}));
  builder.reset();  // a new episode starts filling again from its own first frame
  set_frame_inputs(3);
  EXPECT_EQ(builder.build(state, command, nullptr), (std::vector<float>{6, 3, 3, 3, 6, 3, 3, 3, 6, 3, 3, 3}));
}

TEST_F(ObservationBuilderTest, FrameMajorHistoryOldestFirst) {
  ObservationBuilder builder;
  builder.configure(robot, two_term_contract(robot, HistoryLayout::kFrameMajor, 2));
  set_frame_inputs(1);
  EXPECT_EQ(builder.build(state, command, nullptr), (std::vector<float>{0, 0, 0, 0, 2, 1, 1, 1}));
  set_frame_inputs(7);
  EXPECT_EQ(builder.build(state, command, nullptr), (std::vector<float>{2, 1, 1, 1, 14, 5, 5, 5}));
  set_frame_inputs(3);
  EXPECT_EQ(builder.build(state, command, nullptr), (std::vector<float>{14, 5, 5, 5, 6, 3, 3, 3}));
}

TEST_F(ObservationBuilderTest, HolosomaLayoutAndJointTerms) {
  test::ensure_site_packages();
  const PolicyContract contract = PolicyContract::load(test::holosoma_yaml());
  ObservationBuilder builder;
  builder.configure(robot, contract);
  ASSERT_EQ(builder.total_dim(), 100);
  state.q[3] += 0.2;    // left knee
  state.dq[9] = 2.0;    // right knee
  state.imu.gyro = {0.4, 0.0, -0.8};
  command[kVx] = 0.5;
  command[kVy] = -0.1;
  command[kWz] = 0.3;
  std::vector<double> last_action(29, 0.0);
  last_action[0] = 1.5;
  const std::vector<float>& obs = builder.build(state, command, last_action.data());
  // last_action 0..28 | base_ang_vel 29..31 | cmd_ang 32 | cmd_lin 33..34 | cos 35..36 |
  // joint_pos_rel 37..65 | joint_vel 66..94 | gravity 95..97 | sin 98..99
  EXPECT_FLOAT_EQ(obs[0], 1.5f);
  EXPECT_FLOAT_EQ(obs[29], 0.1f);
  EXPECT_FLOAT_EQ(obs[31], -0.2f);
  EXPECT_FLOAT_EQ(obs[32], 0.3f);
  EXPECT_FLOAT_EQ(obs[33], 0.5f);
  EXPECT_FLOAT_EQ(obs[34], -0.1f);
  EXPECT_NEAR(obs[37 + 3], 0.2f, 1e-6);
  EXPECT_FLOAT_EQ(obs[37 + 0], 0.0f);
  EXPECT_FLOAT_EQ(obs[66 + 9], 0.1f);
  EXPECT_FLOAT_EQ(obs[97], -1.0f);
  // Moving from the start: phase = offsets + one step (not standing yet).
  const double step = 2 * kPi * 0.02 / 1.0;
  EXPECT_NEAR(obs[98], std::sin(step), 1e-6);
  EXPECT_NEAR(obs[99], std::sin(kPi + step), 1e-6);
  EXPECT_NEAR(obs[35], std::cos(step), 1e-6);
}

TEST_F(ObservationBuilderTest, PolicyOrderDiffersFromMotorOrder) {
  PolicyContract contract = two_term_contract(robot, HistoryLayout::kTermMajor, 1);
  std::reverse(contract.joint_names.begin(), contract.joint_names.end());
  std::reverse(contract.default_joint_pos.begin(), contract.default_joint_pos.end());
  contract.observation.terms = {{"joint_pos_rel", 29, {1.0}, 0.0}};
  ObservationBuilder builder;
  builder.configure(robot, contract);
  state.q[0] += 0.3;  // motor 0 = policy index 28
  const std::vector<float>& obs = builder.build(state, command, nullptr);
  EXPECT_NEAR(obs[28], 0.3f, 1e-6);
  EXPECT_NEAR(obs[0], 0.0f, 1e-6);
  EXPECT_EQ(builder.policy_to_motor()[28], 0);
}

TEST(GaitPhase, AdvancesWrapsAndStandsStill) {
  GaitSpec spec;
  spec.period_s = 1.0;
  spec.offsets = {0.0, kPi};
  spec.stand_still_lin = 0.01;
  spec.stand_still_ang = 0.01;
  GaitPhase gait;
  gait.configure(spec, 0.02);
  EXPECT_EQ(gait.phase(), spec.offsets);
  CommandVector moving{};
  moving[kVx] = 0.5;
  const double step = 2 * kPi * 0.02;
  gait.step(moving);
  EXPECT_NEAR(gait.phase()[0], step, 1e-12);
  EXPECT_NEAR(gait.phase()[1], -kPi + step, 1e-12);  // pi + step wraps into [-pi, pi)
  for (int i = 0; i < 49; ++i) gait.step(moving);      // a full period in all
  EXPECT_NEAR(gait.phase()[0], 0.0, 1e-9);
  EXPECT_FALSE(gait.standing());

  CommandVector still{};
  still[kVx] = 0.005;
  still[kVy] = 0.005;   // |(vx, vy)| = 0.0071 < 0.01
  still[kWz] = -0.009;
  gait.step(still);
  EXPECT_TRUE(gait.standing());
  EXPECT_DOUBLE_EQ(gait.phase()[0], kPi);
  EXPECT_DOUBLE_EQ(gait.phase()[1], kPi);
  gait.step(still);
  EXPECT_DOUBLE_EQ(gait.phase()[0], kPi);
  // First moving step: reset to the offsets (not advanced), as holosoma does.
  CommandVector turning{};
  turning[kWz] = 0.02;
  gait.step(turning);
  EXPECT_FALSE(gait.standing());
  EXPECT_EQ(gait.phase(), spec.offsets);
  gait.step(turning);
  EXPECT_NEAR(gait.phase()[0], step, 1e-12);
  // Lateral-only speed above threshold counts as moving (norm of (vx, vy)).
  gait.reset();
  CommandVector diagonal{};
  diagonal[kVx] = 0.008;
  diagonal[kVy] = 0.008;
  gait.step(diagonal);
  EXPECT_FALSE(gait.standing());
}

TEST_F(ObservationBuilderTest, ObservationResetRestartsGait) {
  PolicyContract contract = two_term_contract(robot, HistoryLayout::kTermMajor, 1);
  contract.observation.terms = {{"gait_phase", 4, {1.0}, 0.0}};
  contract.gait.period_s = 0.8;
  ObservationBuilder builder;
  builder.configure(robot, contract);
  command[kVx] = 0.5;
  for (int i = 0; i < 7; ++i) builder.build(state, command, nullptr);
  builder.reset();
  const std::vector<float>& obs = builder.build(state, command, nullptr);
  const double step = 2 * kPi * 0.02 / 0.8;
  EXPECT_NEAR(obs[0], std::sin(step), 1e-6);
  EXPECT_NEAR(obs[1], std::cos(step), 1e-6);
  EXPECT_NEAR(obs[2], std::sin(kPi + step), 1e-6);
  EXPECT_NEAR(obs[3], std::cos(kPi + step), 1e-6);
}

TEST_F(ObservationBuilderTest, RefusesUnknownTermAndWrongDim) {
  PolicyContract contract = two_term_contract(robot, HistoryLayout::kTermMajor, 1);
  contract.observation.terms = {{"joint_vel", 12, {1.0}, 0.0}};
  ObservationBuilder builder;
  EXPECT_THROW(builder.configure(robot, contract), ContractError);
  contract.observation.terms = {{"wind_speed", 1, {1.0}, 0.0}};
  EXPECT_THROW(builder.configure(robot, contract), ContractError);
}

}  // namespace
}  // namespace handoff
