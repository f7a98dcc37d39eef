#include <cmath>
#include <filesystem>

#include "policy/policy_runner.hpp"
#include "test_support.hpp"

namespace handoff {
namespace {

using test::TempDir;

class PolicyContractTest : public ::testing::Test {
 protected:
  void SetUp() override {
    test::ensure_site_packages();
    robot = RobotConfig::load(test::robot_yaml());
    holosoma_text = test::read_text(test::holosoma_yaml());
  }
  // Parses an edited holosoma contract as if it lived in config/policies/x.yaml.
  PolicyContract edited(const std::string& pattern, const std::string& replacement) {
    return PolicyContract::parse_yaml(test::replace_once(holosoma_text, pattern, replacement),
                                      test::source_path("config/policies/x.yaml"));
  }
  std::string validation_error(const PolicyContract& contract) {
    try {
      contract.validate_against(robot);
    } catch (const ContractError& e) {
      return e.what();
    }
    return "";
  }
  RobotConfig robot;
  std::string holosoma_text;
};

TEST_F(PolicyContractTest, HolosomaContractLoadsAndValidates) {
  const PolicyContract contract = PolicyContract::load(test::holosoma_yaml());
  EXPECT_EQ(contract.name, "holosoma-g1-walk");
  EXPECT_EQ(contract.input_name, "actor_obs");
  EXPECT_EQ(contract.output_name, "action");
  EXPECT_EQ(contract.num_actions(), 29);
  EXPECT_EQ(contract.observation.frame_dim(), 100);
  EXPECT_EQ(contract.observation.total_dim(), 100);
  EXPECT_EQ(contract.observation.history_layout, HistoryLayout::kTermMajor);
  ASSERT_EQ(contract.action_scale.size(), 29u);  // broadcast from [0.25]
  EXPECT_DOUBLE_EQ(contract.action_scale[17], 0.25);
  EXPECT_EQ(contract.action_offset, contract.default_joint_pos);  // offset: default
  EXPECT_DOUBLE_EQ(contract.action_clip, 100.0);
  EXPECT_DOUBLE_EQ(contract.command.ranges[kRightWristZ][1], 0.6);
  EXPECT_DOUBLE_EQ(contract.command.ranges[kHeight][0], 0.3);
  EXPECT_DOUBLE_EQ(contract.command.hold[kHeight], 0.76);
  EXPECT_DOUBLE_EQ(contract.gait.period_s, 1.0);
  EXPECT_TRUE(std::filesystem::exists(contract.onnx_path)) << contract.onnx_path;
  EXPECT_NE(contract.onnx_path.find("holosoma_inference/models/loco/g1_29dof/ppo_g1_29dof.onnx"), std::string::npos);
  EXPECT_NO_THROW(contract.validate_against(robot));
  EXPECT_NO_THROW(contract.validate_timing(500.0));
  EXPECT_EQ(contract.decimation(500.0), 10);
  EXPECT_THROW(contract.validate_timing(480.0), ContractError);  // 9.6 ticks
}

TEST_F(PolicyContractTest, TemplateContractHasNoOnnxAndValidates) {
  const PolicyContract contract = PolicyContract::load(test::template_yaml());
  EXPECT_TRUE(contract.onnx_path.empty());
  EXPECT_EQ(contract.observation.total_dim(), 1177);
  EXPECT_EQ(contract.observation.history_layout, HistoryLayout::kFrameMajor);
  EXPECT_NO_THROW(contract.validate_against(robot));
}

TEST_F(PolicyContractTest, RelativeOnnxPathResolvesNextToYaml) {
  const PolicyContract contract =
      edited("pkg:holosoma_inference/models/loco/g1_29dof/ppo_g1_29dof.onnx", "models/walk.onnx");
  EXPECT_EQ(contract.onnx_path, test::source_path("config/policies/models/walk.onnx"));
}

TEST_F(PolicyContractTest, HolosomaGainDigitsPass) {
  // holosoma's metadata kp for hip pitch vs the robot's 40.17923863450712.
  const PolicyContract contract = edited("kp: \\[40.179238635", "kp: [40.179238471");
  EXPECT_NO_THROW(contract.validate_against(robot));
}

TEST_F(PolicyContractTest, MismatchesAreNamed) {
  EXPECT_EQ(validation_error(edited("kp: \\[40.179238635, 99.098427777, 40.179238635, 99.098427777",
                                    "kp: [40.179238635, 99.098427777, 40.179238635, 12.0")),
            "joint 'left_knee_joint': contract kp 12 != robot kp 99.09842778 (" +
                test::source_path("config/policies/x.yaml") + ")");
  EXPECT_NE(validation_error(edited("  - left_knee_joint", "  - left_knee")).find("joint 'left_knee'"),
            std::string::npos);
  EXPECT_NE(validation_error(edited("robot: g1_29dof", "robot: h1")).find("contract robot 'h1'"), std::string::npos);
  EXPECT_NE(validation_error(edited("kd: \\[2.557889775", "kd: [2.7")).find("kd 2.7 != robot kd"), std::string::npos);
  EXPECT_NE(validation_error(edited("default_joint_pos: \\[-0.312", "default_joint_pos: [-0.3")).find("default_pos -0.3"),
            std::string::npos);
  const std::string obs_error = validation_error(edited("shape: \\[1, 100\\]", "shape: [1, 101]"));
  EXPECT_NE(obs_error.find("= 100 != input 'actor_obs' shape[1] 101"), std::string::npos) << obs_error;
  EXPECT_NE(validation_error(edited("shape: \\[1, 29\\]", "shape: [1, 28]")).find("!= num_actions 29"),
            std::string::npos);
  EXPECT_NE(validation_error(edited("name: joint_vel, dim: 29", "name: joint_velocity, dim: 29"))
                .find("unknown observation term 'joint_velocity'"),
            std::string::npos);
  EXPECT_NE(validation_error(edited("name: command_ang_vel, dim: 1", "name: command_ang_vel, dim: 2"))
                .find("observation term 'command_ang_vel': contract dim 2 != 1"),
            std::string::npos);
}

TEST_F(PolicyContractTest, ParseErrorsNameTheField) {
  const std::string file = test::source_path("config/policies/x.yaml");
  struct Case { std::string pattern, replacement, field; };
  const std::vector<Case> cases = {
      {"control_period_s: 0.02\n", "", "'control_period_s'"},
      {"  scale: \\[0.25\\]", "  scale: [0.25, 0.5]", "action.scale"},
      {"  offset: default", "  offset: dflt", "action.offset"},
      {"    vy: \\[-1.0, 1.0\\]", "    vy: [1.0, -1.0]", "command.ranges.vy"},
      {"    left_wrist: \\[\\[-0.6, 0.6\\], \\[-0.6, 0.6\\], \\[-0.6, 0.6\\]\\]", "    left_wrist: [[-0.6, 0.6]]",
       "command.ranges.left_wrist"},
      {"  hold: \\[0.0, 0.0, 0.0, 0.76", "  hold: [0.0, 0.0, 0.76", "command.hold"},
      {"  history_layout: term_major", "  history_layout: sideways", "observation.history_layout"},
      {"    - \\{name: joint_vel, dim: 29, scale: 0.05\\}", "    - {name: joint_vel, scale: 0.05}",
       "observation.terms[6].dim"},
      {"gait:\n  period_s: 1.0\n", "gait:\n  period_s: zero\n", "gait.period_s"},
      {"kd: \\[2.557889775, ", "kd: [", "'kd'"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    try {
      edited(cases[i].pattern, cases[i].replacement);
      ADD_FAILURE() << "case " << i << " did not throw";
    } catch (const ContractError& e) {
      EXPECT_NE(std::string(e.what()).find(cases[i].field), std::string::npos) << "case " << i << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    }
  }
}

// Found by fuzz_contract_yaml: a section of the wrong kind (here `onnx` as a scalar) is a
// ContractError naming the file and the field, not a yaml-cpp exception escaping the loader.
TEST_F(PolicyContractTest, SectionOfTheWrongKindIsAContractError) {
  const std::string file = test::source_path("config/policies/x.yaml");
  try {
    edited("onnx:\n  file: [^\n]*\n  input: [^\n]*\n  output: [^\n]*\n", "onnx:\n  file :G1 pkg:holosoma_inf\n");
    ADD_FAILURE() << "did not throw";
  } catch (const ContractError& e) {
    EXPECT_NE(std::string(e.what()).find("onnx"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
  }
}

TEST_F(PolicyContractTest, OnnxMetadataContract) {
  TempDir dir;
  // An Identity model carrying a (template-derived) contract in its metadata.
  const std::string contract_text = test::read_text(test::template_yaml());
  const std::string model = dir.path("student.onnx");
  test::write_binary(model, test::onnx_writer::identity_model("obs", "actions", 4, "handoff_contract", contract_text));
  const PolicyContract contract = PolicyContract::load(model);
  EXPECT_EQ(contract.name, "handoff-student");
  EXPECT_EQ(contract.onnx_path, std::filesystem::absolute(model).lexically_normal().string());
  EXPECT_NE(contract.source_path.find("handoff_contract"), std::string::npos);
}

TEST_F(PolicyContractTest, OnnxSidecarContract) {
  TempDir dir;
  const PolicyContract reference = PolicyContract::load(test::holosoma_yaml());
  const std::string model = dir.path("walker.onnx");
  std::filesystem::copy_file(reference.onnx_path, model);
  // holosoma's model has no handoff_contract metadata: without a sidecar it is refused.
  try {
    PolicyContract::load(model);
    ADD_FAILURE() << "expected ContractError";
  } catch (const ContractError& e) {
    EXPECT_NE(std::string(e.what()).find("walker.onnx.contract.yaml"), std::string::npos) << e.what();
  }
  dir.write("walker.onnx.contract.yaml", holosoma_text);
  const PolicyContract contract = PolicyContract::load(model);
  EXPECT_EQ(contract.onnx_path, model);
  EXPECT_EQ(contract.source_path, model + ".contract.yaml");
  EXPECT_NO_THROW(contract.validate_against(robot));
}

TEST_F(PolicyContractTest, PolicyRunnerChecksGraphAgainstContract) {
  const PolicyContract contract = PolicyContract::load(test::holosoma_yaml());
  PolicyRunner runner;
  ASSERT_NO_THROW(runner.load(contract));
  EXPECT_EQ(runner.input_dim(), 100);
  EXPECT_EQ(runner.output_dim(), 29);
  std::vector<float> obs(100, 0.0f), actions(29, std::nanf(""));
  obs[30] = 0.1f;
  runner.run(obs.data(), actions.data());
  for (float a : actions) EXPECT_TRUE(std::isfinite(a));

  PolicyContract wrong_name = contract;
  wrong_name.input_name = "obs";
  try {
    PolicyRunner().load(wrong_name);
    ADD_FAILURE() << "expected ContractError";
  } catch (const ContractError& e) {
    EXPECT_NE(std::string(e.what()).find("ONNX input name 'actor_obs' != contract 'obs'"), std::string::npos) << e.what();
  }
  PolicyContract wrong_shape = contract;
  wrong_shape.output_shape = {1, 12};
  try {
    PolicyRunner().load(wrong_shape);
    ADD_FAILURE() << "expected ContractError";
  } catch (const ContractError& e) {
    EXPECT_NE(std::string(e.what()).find("shape [1, 29] != contract [1, 12]"), std::string::npos) << e.what();
  }
  PolicyContract missing = contract;
  missing.onnx_path = "/nonexistent/model.onnx";
  EXPECT_THROW(PolicyRunner().load(missing), ContractError);
}

TEST(SitePackages, EnvironmentOverrides) {
  const char* saved = std::getenv("HANDOFF_SITE_PACKAGES");
  const std::string restore = saved ? saved : "";
  ::setenv("HANDOFF_SITE_PACKAGES", "/opt/elsewhere", 1);
  EXPECT_EQ(site_packages_dir(), "/opt/elsewhere");
  ::unsetenv("HANDOFF_SITE_PACKAGES");
  EXPECT_EQ(site_packages_dir(), HANDOFF_SITE_PACKAGES);  // the build's venv, compiled in
  if (saved) ::setenv("HANDOFF_SITE_PACKAGES", restore.c_str(), 1);
}

}  // namespace
}  // namespace handoff

namespace handoff {
namespace {

// The bound output tensor must be our buffer: an Identity graph echoes the input.
TEST(PolicyRunner, BoundBuffersCarryData) {
  test::TempDir dir;
  PolicyContract contract;
  contract.source_path = "identity";
  contract.onnx_path = test::write_binary(dir.path("identity.onnx"), test::onnx_writer::identity_model("x", "y", 4));
  contract.input_name = "x";
  contract.output_name = "y";
  contract.input_shape = {1, 4};
  contract.output_shape = {1, 4};
  PolicyRunner runner;
  runner.load(contract);
  const float obs[4] = {1.5f, -2.0f, 3.25f, 0.0f};
  float actions[4] = {9, 9, 9, 9};
  runner.run(obs, actions);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(actions[i], obs[i]);
  runner.input()[2] = 7.0f;
  runner.run();
  EXPECT_EQ(runner.output()[2], 7.0f);
}

}  // namespace
}  // namespace handoff
