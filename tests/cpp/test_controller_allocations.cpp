// Counts heap allocations during steady-state Controller::update(). The test binary
// links runtime/bench/allocation_counter.cpp (its global operator new/delete count
// only inside an AllocationCount scope, so the rest of the suite is unaffected).
#include <algorithm>
#include <cmath>
#include <new>
#include <vector>

#include "bench/allocation_counter.hpp"
#include "policy/policy_runner.hpp"
#include "ik/diff_ik_arms.hpp"
#include <filesystem>
#include <mujoco/mujoco.h>
#include "test_support.hpp"

namespace handoff {
namespace {

// The counter itself: every form of operator new counts, only inside a scope, scopes nest.
TEST(AllocationCount, CountsEveryFormOfNewInsideScopesOnly) {
  // volatile pointers: the compiler may not elide a new/delete pair it can see
  int* volatile before = new int(1);                     // outside any scope: not counted
  delete before;
  bench::AllocationCount outer;
  int* volatile one = new int(2);
  double* volatile many = new double[8];
  char* volatile nothrow = new (std::nothrow) char('x');
  struct alignas(64) Wide { double v[8]; };
  Wide* volatile wide = new Wide();
  delete one;
  delete[] many;
  delete nothrow;
  delete wide;
  {
    bench::AllocationCount inner;
    std::vector<int> v(100);
    EXPECT_EQ(inner.count(), 1);
  }
  EXPECT_EQ(outer.count(), 5);                           // the inner scope's vector included
}

// ONNX Runtime's Session::Run makes a few dozen small allocations of its own per
// call (execution frame bookkeeping) that no session option removes. So: ticks
// without a policy step must not allocate at all, and a policy tick must allocate
// exactly what a bare PolicyRunner::run does - the controller adds nothing.
TEST(ControllerAllocations, SteadyStateUpdateDoesNotAllocate) {
  test::ensure_site_packages();
  const RobotConfig robot = RobotConfig::load(test::robot_yaml());
  const PolicyContract contract = PolicyContract::load(test::holosoma_yaml());

  const long ort_run_allocations = test::ort_run_allocations(contract);

  ControllerConfig config = RuntimeFile::load(test::source_path("config/runtime/sim.yaml")).controller;
  config.stand_up_duration_s = 0.05;
  Controller controller;
  controller.configure(robot, contract, config);
  int64_t time_ns = 1'000'000'000;
  controller.activate(time_ns);
  RobotState state = test::standing_state(robot, time_ns);
  controller.request(OperatorRequest::kStart, time_ns);
  CommandVector command = contract.command.hold;
  command[kVx] = 0.4;
  auto tick = [&] {
    time_ns += 2'000'000;
    state.time_ns = time_ns;
    controller.update(time_ns, 2'000'000, state);
  };
  for (int i = 0; i < 100; ++i) tick();  // through stand-up into POLICY, warm
  ASSERT_EQ(controller.mode(), SafetyMode::kPolicy);

  long tracker_tick_allocations = 0, policy_tick_allocations_max = 0, policy_runs = 0;
  for (int i = 0; i < 200; ++i) {
    bench::AllocationCount scope;
    if (i % 25 == 0) controller.set_command(command, time_ns);
    tick();
    if (controller.telemetry().policy_ran) {
      ++policy_runs;
      policy_tick_allocations_max = std::max(policy_tick_allocations_max, scope.count());
    } else {
      tracker_tick_allocations += scope.count();
    }
  }
  EXPECT_EQ(policy_runs, 20);
  EXPECT_EQ(controller.mode(), SafetyMode::kPolicy);
  EXPECT_EQ(tracker_tick_allocations, 0) << "allocations in 180 ticks without a policy step";
  EXPECT_LE(policy_tick_allocations_max, ort_run_allocations)
      << "a policy tick allocates more than ONNX Runtime's own Run (" << ort_run_allocations << ")";
  RecordProperty("ort_run_allocations", static_cast<int>(ort_run_allocations));
}

// Attribution by call stack: what Session::Run allocates is ONNX Runtime's, a plain new
// in our code is ours.
TEST(AllocationCount, AttributesOnnxRuntimeAndOurs) {
  test::ensure_site_packages();
  const PolicyContract contract = PolicyContract::load(test::holosoma_yaml());
  PolicyRunner bare;
  bare.load(contract);
  bare.run();
  ASSERT_TRUE(bench::set_attribution(true)) << "libonnxruntime not found in the process";
  long ort = 0, ours = 0, total = 0;
  {
    bench::AllocationCount scope;
    int* volatile mine = new int(3);
    delete mine;
    bare.run();
    ort = scope.ort();
    ours = scope.ours();
    total = scope.count();
  }
  bench::set_attribution(false);
  bench::clear_our_allocation_stacks();
  EXPECT_EQ(ours, 1);
  EXPECT_GT(ort, 0);
  EXPECT_EQ(ort + ours, total);
}

// The student's contract (11-frame history, 1177 inputs) with the CoP filter on, as
// sim.yaml runs it: walking, turning and reaching, nothing of ours allocates on any
// tick. ONNX Runtime's own count per Run varies from call to call, so a policy tick's
// total minus a bare Run's is no measure of ours: each allocation is attributed by stack.
TEST(ControllerAllocations, StudentContractAllocatesNothingOfOurs) {
  test::ensure_site_packages();
  const RobotConfig robot = RobotConfig::load(test::robot_yaml());
  const PolicyContract contract =
      PolicyContract::load(test::source_path("config/policies/handoff_student_cpu_demo.onnx"));
  ASSERT_EQ(contract.observation.history_length, 11);
  ControllerConfig config = RuntimeFile::load(test::source_path("config/runtime/sim.yaml")).controller;
  ASSERT_TRUE(config.cop_filter.enabled);
  config.stand_up_duration_s = 0.05;
  Controller controller;
  controller.configure(robot, contract, config);
  int64_t time_ns = 1'000'000'000;
  controller.activate(time_ns);
  RobotState state = test::standing_state(robot, time_ns);
  controller.request(OperatorRequest::kStart, time_ns);
  int64_t k = 0;
  const std::vector<double> pose = robot.default_pose();
  auto tick = [&] {
    time_ns += 2'000'000;
    state.time_ns = time_ns;
    ++state.tick;
    // small deterministic motion: the CoP filter and the gait clock see changing states
    for (int j = 0; j < robot.num_joints(); ++j) state.q[j] = pose[j] + 0.01 * std::sin(0.01 * k + j);
    ++k;
    controller.update(time_ns, 2'000'000, state);
  };
  CommandVector command = contract.command.hold;
  controller.set_command(command, time_ns);
  for (int i = 0; i < 200; ++i) tick();  // through stand-up into POLICY, warm
  ASSERT_EQ(controller.mode(), SafetyMode::kPolicy);

  ASSERT_TRUE(bench::set_attribution(true));
  bench::clear_our_allocation_stacks();
  long ours = 0, ort = 0, policy_runs = 0;
  for (int i = 0; i < 3000; ++i) {
    bench::AllocationCount scope;
    if (i % 25 == 0) {  // a 20 Hz planner: walk, turn, change height and wrists in turn
      command = contract.command.hold;
      command[kVx] = 0.3 * std::sin(0.002 * i);
      command[kWz] = 0.2 * std::cos(0.003 * i);
      command[kHeight] += 0.02 * std::sin(0.004 * i);
      command[kLeftWristX] += 0.05 * std::sin(0.005 * i);
      controller.set_command(command, time_ns);
    }
    tick();
    ours += scope.ours();
    ort += scope.ort();
    if (controller.telemetry().policy_ran) ++policy_runs;
  }
  bench::set_attribution(false);
  EXPECT_EQ(controller.mode(), SafetyMode::kPolicy);
  EXPECT_EQ(policy_runs, 300);
  EXPECT_GT(ort, 0);
  EXPECT_EQ(ours, 0) << "allocations of ours in 3000 ticks; their stacks follow on stderr";
  if (ours != 0) bench::print_our_allocation_stacks(stderr);
  bench::clear_our_allocation_stacks();
}

// The compiled IK arm head runs at the policy rate inside the eval stepper: its steps
// (objective, box QP, kinematics) must not allocate either.
TEST(ControllerAllocations, DiffIkStepDoesNotAllocate) {
  if (!std::filesystem::exists(HANDOFF_SCENE_XML)) GTEST_SKIP() << "scene not generated";
  char error[1000] = "";
  mjModel* model = mj_loadXML(HANDOFF_SCENE_XML, nullptr, error, sizeof error);
  ASSERT_NE(model, nullptr) << error;
  const RobotConfig robot = RobotConfig::load(test::robot_yaml());
  std::vector<int> arm;
  for (int i = 15; i < 29; ++i) arm.push_back(i);
  std::vector<double> ready(arm.size(), 0.3), q = robot.default_pose();
  long during = -1;
  {
    DiffIkArms ik(model, robot.joint_names(), arm, ready, DiffIkConfig{});
    ik.reset(q.data());
    const double left[3] = {0.5, 0.4, 0.3}, right[3] = {0.1, -0.2, -0.3};  // far: every call iterates
    ik.set_targets(left, right);
    ik.step(q.data());
    bench::AllocationCount scope;
    for (int call = 0; call < 20; ++call) {
      q[12] += 0.001;  // the waist moves: the frozen joints are refreshed
      ik.step(q.data());
    }
    during = scope.count();
    EXPECT_GT(ik.stats().iterations, 20);
  }
  mj_deleteModel(model);
  EXPECT_EQ(during, 0);
}

}  // namespace
}  // namespace handoff
