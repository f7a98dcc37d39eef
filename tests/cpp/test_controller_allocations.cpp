// Counts heap allocations during steady-state Controller::update(). The test binary
// links runtime/bench/allocation_counter.cpp (its global operator new/delete count
// only inside an AllocationCount scope, so the rest of the suite is unaffected).
#include <algorithm>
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

  ControllerConfig config = ControllerConfig::load(test::source_path("config/runtime/sim.yaml"));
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
