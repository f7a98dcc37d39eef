// Strict configuration: duplicate keys rejected in every YAML the C++ side loads,
// every rate/timeout/threshold in range, non-regular files refused without blocking,
// malformed LCM URLs refused; the runtime exits 2 naming the field.
#include <sys/stat.h>

#include <chrono>
#include <future>

#include "transport/lcm/lcm_link.hpp"
#include "common/yaml_fields.hpp"
#include "process_support.hpp"
#include "test_support.hpp"

namespace handoff {
namespace {

using test::TempDir;

std::string error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(StrictConfig, DuplicateKeysAreRejectedInEveryLoader) {
  TempDir dir;
  // The runtime YAML (controller section and the whole-file validation).
  const std::string runtime = test::read_text(test::source_path("config/runtime/sim.yaml"));
  const std::string dup_runtime =
      dir.write("runtime.yaml", test::replace_once(runtime, "  stand_up_duration_s: 2.0\n",
                                                   "  stand_up_duration_s: 2.0\n  stand_up_duration_s: 0.1\n"));
  std::string message = error_of([&] { RuntimeFile::load(dup_runtime); });
  EXPECT_NE(message.find("field 'controller.stand_up_duration_s': duplicate key (lines 9 and 10)"), std::string::npos)
      << message;
  // The whole file, as the runtime reads it: exit 2 naming the key.
  const std::string dup_top = dir.write("top.yaml", runtime + "\nrobot: config/robots/g1_29dof.yaml\n");
  if (std::filesystem::exists(HANDOFF_RUNTIME_EXE)) {
    int code = 0;
    const std::string out =
        test::run_shell("timeout 20 '" + std::string(HANDOFF_RUNTIME_EXE) + "' --config '" + dup_top + "'", &code);
    EXPECT_EQ(code, 2) << out;
    EXPECT_NE(out.find("field 'robot': duplicate key (lines 2 and "), std::string::npos) << out;
  }

  // The robot YAML.
  const std::string robot = test::read_text(test::robot_yaml());
  const std::string dup_robot =
      dir.write("robot.yaml", test::replace_once(robot, "num_joints: 29\n", "num_joints: 29\nnum_joints: 23\n"));
  message = error_of([&] { RobotConfig::load(dup_robot); });
  EXPECT_NE(message.find("field 'num_joints': duplicate key"), std::string::npos) << message;

  // A policy contract (sidecar YAML), nested keys too.
  const std::string contract = test::read_text(test::holosoma_yaml());
  const std::string dup_contract = dir.write(
      "contract.yaml", test::replace_once(contract, "control_period_s: 0.02\n", "control_period_s: 0.02\ncontrol_period_s: 0.01\n"));
  message = error_of([&] { PolicyContract::load(dup_contract); });
  EXPECT_NE(message.find("field 'control_period_s': duplicate key"), std::string::npos) << message;
  const std::string nested = yaml_fields::find_duplicate_key(YAML::Load("a: {b: 1, c: [ {d: 1, d: 2} ]}"));
  EXPECT_EQ(nested, "field 'a.c[0].d': duplicate key (lines 1 and 1)");
  EXPECT_EQ(yaml_fields::find_duplicate_key(YAML::Load("a: 1\nb: {a: 2}\n")), "");

  // The composite contract (its own YAML text).
  const std::string composite = test::read_text(test::source_path("config/policies/holosoma_g1_wbc.yaml"));
  const std::string dup_composite =
      dir.write("wbc.yaml", test::replace_once(composite, "\nname: ", "\nname: twice\nname: "));
  message = error_of([&] { PolicyContract::load(dup_composite); });
  EXPECT_NE(message.find("field 'name': duplicate key"), std::string::npos) << message;
}

TEST(StrictConfig, OutOfRangeThresholdsNameTheField) {
  TempDir dir;
  const std::string base = test::read_text(test::source_path("config/runtime/sim.yaml"));
  struct Case { const char* from; const char* to; const char* field; };
  const Case cases[] = {
      {"tracker_rate_hz: 500", "tracker_rate_hz: 1e9", "'controller.tracker_rate_hz': must be in [50, 2000]"},
      {"tracker_rate_hz: 500", "tracker_rate_hz: 10", "'controller.tracker_rate_hz': must be in [50, 2000]"},
      {"max_tilt_rad: 1.0", "max_tilt_rad: 100", "'controller.safety.max_tilt_rad': must be in (0, 1.5708]"},
      {"state_timeout_s: 0.05", "state_timeout_s: 1e9", "'controller.safety.state_timeout_s': must be in (0, 1]"},
      {"lost_connection_s: 0.1", "lost_connection_s: 2", "'controller.safety.lost_connection_s'"},
      {"damping_kd_scale: 1.0", "damping_kd_scale: 0", "'controller.damping_kd_scale': must be in (0, 10]"},
      {"stand_up_duration_s: 2.0", "stand_up_duration_s: 0", "'controller.stand_up_duration_s': must be in (0, 60]"},
      {"command_timeout_s: 0.5", "command_timeout_s: 5", "'controller.command_timeout_s': must be in [0, 1]"},
      {"max_angular_velocity_rad_s: 10.0", "max_angular_velocity_rad_s: 1e6", "'controller.safety.max_angular_velocity_rad_s'"},
      {"joint_velocity_factor: 1.5", "joint_velocity_factor: 0", "'controller.safety.joint_velocity_factor'"},
      {"max_repeated_states: 3", "max_repeated_states: 0", "'controller.link.max_repeated_states': must be in [1, 1000]"},
      {"max_state_lag_s: 0.075", "max_state_lag_s: 5", "'controller.link.max_state_lag_s': must be in (0, 1]"},
      {"max_rate_hz: 100", "max_rate_hz: 1e6", "'controller.planner.max_rate_hz': must be in [1, 2000]"},
      {"burst: 10", "burst: 0", "'controller.planner.burst': must be in [1, 1000]"},
      {"max_request_age_s: 0.5", "max_request_age_s: 0", "'controller.operator.max_request_age_s': must be in (0, 10]"},
      {"      remote: \\[remote\\]", "      remote: [lcm, ghost]", "'controller.operator.estop_reset.remote[1]': unknown source 'ghost'"},
      {"      remote: \\[remote\\]", "      remote: []", "'controller.operator.estop_reset.remote': an e-stop nobody may reset"},
  };
  for (const Case& c : cases) {
    const std::string file = dir.write("bad.yaml", test::replace_once(base, c.from, c.to));
    const std::string message = error_of([&] { RuntimeFile::load(file); });
    EXPECT_NE(message.find(c.field), std::string::npos) << c.to << ": " << message;
  }
}

TEST(StrictConfig, NonRegularFilesAreRefusedWithoutBlocking) {
  TempDir dir;
  const std::string fifo = dir.path("config.fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // Opening a FIFO for reading blocks until a writer comes: the check must not open it.
  auto loading = std::async(std::launch::async, [&] { return error_of([&] { yaml_fields::load_file(fifo); }); });
  ASSERT_EQ(loading.wait_for(std::chrono::seconds(5)), std::future_status::ready) << "load_file blocked on a FIFO";
  EXPECT_NE(loading.get().find("not a regular file (a FIFO)"), std::string::npos);
  EXPECT_NE(error_of([&] { yaml_fields::load_file(dir.path("")); }).find("not a regular file (a directory)"),
            std::string::npos);
  auto contract = std::async(std::launch::async, [&] { return error_of([&] { PolicyContract::load(fifo); }); });
  ASSERT_EQ(contract.wait_for(std::chrono::seconds(5)), std::future_status::ready) << "contract load blocked";
  EXPECT_NE(contract.get().find("not a regular file"), std::string::npos);

  // The runtime refuses a FIFO as --config (exit 2, one line) instead of hanging.
  if (!std::filesystem::exists(HANDOFF_RUNTIME_EXE)) GTEST_SKIP() << "build handoff-runtime first";
  int code = 0;
  const std::string out = test::run_shell("timeout 10 '" + std::string(HANDOFF_RUNTIME_EXE) + "' --config '" + fifo + "'", &code);
  EXPECT_EQ(code, 2) << out;
  EXPECT_NE(out.find("configuration error: " + fifo + ": not a regular file (a FIFO)"), std::string::npos) << out;
}

TEST(StrictConfig, MalformedLcmUrlsExitTwo) {
  EXPECT_EQ(lcm_transport::lcm_url_problem("udpm://239.255.76.67:7667?ttl=0"), "");
  EXPECT_EQ(lcm_transport::lcm_url_problem("udpm://"), "");
  EXPECT_EQ(lcm_transport::lcm_url_problem("memq://"), "");
  EXPECT_NE(lcm_transport::lcm_url_problem("udpm239.255.76.67"), "");
  EXPECT_NE(lcm_transport::lcm_url_problem("udpm://10.0.0.1:7667").find("not a multicast address"), std::string::npos);
  EXPECT_NE(lcm_transport::lcm_url_problem("udpm://239.255.76.67:99999").find("port"), std::string::npos);
  EXPECT_NE(lcm_transport::lcm_url_problem("udpm://239.255.76.67:7667?ttl=300").find("ttl"), std::string::npos);
  EXPECT_NE(lcm_transport::lcm_url_problem("udpm://239.255.76.67:7667?tll=1").find("unknown udpm option 'tll'"),
            std::string::npos);
  EXPECT_NE(lcm_transport::lcm_url_problem("carrier://pigeon").find("unknown LCM provider"), std::string::npos);

  TempDir dir;
  const std::string base = test::read_text(test::source_path("config/runtime/sim.yaml"));
  const std::string file = dir.write("bad_url.yaml", test::replace_once(base, "udpm://239.255.76.67:7667\\?ttl=0",
                                                                          "udpm://239.255.76.67:7667?ttl=banana"));
  if (!std::filesystem::exists(HANDOFF_RUNTIME_EXE)) GTEST_SKIP() << "build handoff-runtime first";
  int code = 0;
  std::string out = test::run_shell("timeout 20 '" + std::string(HANDOFF_RUNTIME_EXE) + "' --config '" + file + "'", &code);
  EXPECT_EQ(code, 2) << out;
  EXPECT_NE(out.find("field 'transport.url': ttl 'banana' is not in 0..255"), std::string::npos) << out;
  out = test::run_shell("timeout 20 '" + std::string(HANDOFF_RUNTIME_EXE) +
                            "' --config config/runtime/sim.yaml --lcm-url udpm://1.2.3.4:7667", &code);
  EXPECT_EQ(code, 2) << out;
  EXPECT_NE(out.find("--lcm-url: '1.2.3.4' is not a multicast address"), std::string::npos) << out;
}

TEST(StrictConfig, OutOfRangeThresholdExitsTwoNamingTheField) {
  if (!std::filesystem::exists(HANDOFF_RUNTIME_EXE)) GTEST_SKIP() << "build handoff-runtime first";
  TempDir dir;
  const std::string base = test::read_text(test::source_path("config/runtime/sim.yaml"));
  const std::string file = dir.write("rate.yaml", test::replace_once(base, "tracker_rate_hz: 500", "tracker_rate_hz: 1e9"));
  int code = 0;
  const std::string out = test::run_shell("timeout 20 '" + std::string(HANDOFF_RUNTIME_EXE) + "' --config '" + file + "'", &code);
  EXPECT_EQ(code, 2) << out;
  EXPECT_NE(out.find("<3>[runtime] configuration error: " + file + ": field 'controller.tracker_rate_hz': must be in"),
            std::string::npos)
      << out;
}

}  // namespace
}  // namespace handoff
