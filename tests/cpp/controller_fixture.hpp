// A configured-but-not-started Controller on the holosoma walker with a robot that holds
// its pose: the set-up the controller and fault-reaction tests share.
#pragma once

#include <vector>

#include "test_support.hpp"

namespace handoff::test {

class ControllerFixture : public ::testing::Test {
 protected:
  static constexpr int64_t kTickNs = 2'000'000;  // 500 Hz

  void SetUp() override {
    ensure_site_packages();
    robot = RobotConfig::load(robot_yaml());
    contract = PolicyContract::load(holosoma_yaml());
    config = RuntimeFile::load(source_path("config/runtime/sim.yaml")).controller;
    config.stand_up_duration_s = 0.1;  // 50 ticks
    state = standing_state(robot);
  }
  // One tick of a robot that holds its pose; the state is fresh.
  const JointCommand& tick() {
    time_ns += kTickNs;
    state.time_ns = time_ns;
    ++state.tick;
    return controller.update(time_ns, kTickNs, state);
  }
  // configure -> activate -> operator start -> stand-up done (POLICY).
  void start_and_reach_policy() {
    controller.configure(robot, contract, config);
    controller.activate(time_ns);
    tick();
    controller.request(OperatorRequest::kStart, time_ns);
    for (int i = 0; i < 200 && controller.mode() != SafetyMode::kPolicy; ++i) tick();
    ASSERT_EQ(controller.mode(), SafetyMode::kPolicy);
  }
  // The safety events since the last call.
  std::vector<SafetyEvent> events() {
    std::vector<SafetyEvent> out;
    SafetyEvent e;
    while (controller.pop_event(&e)) out.push_back(e);
    return out;
  }

  RobotConfig robot;
  PolicyContract contract;
  ControllerConfig config;
  RobotState state;
  Controller controller;
  int64_t time_ns = 1'000'000'000;
};

}  // namespace handoff::test
