// The runtime's links under hostile or careless peers, as processes over real LCM and
// DDS inside a private network namespace (process_support.hpp): two planners, a
// flooder, replayed seqs and operator requests, re-sent / replayed / backwards / delayed
// robot states, a second rt/lowstate writer. The LCM peers are a Python driver
// (link_drivers/lcm_link_driver.py, the project's venv and generated LCM types).
#include <gtest/gtest.h>

#include <regex>
#include <sstream>

#include "process_support.hpp"

namespace handoff {
namespace {

using test::binaries_built;
using test::namespaces_available;

const std::string kPython = std::string(HANDOFF_SOURCE_DIR) + "/.venv/bin/python";

std::string find(const std::string& text, const std::string& pattern) {
  std::smatch match;
  return std::regex_search(text, match, std::regex(pattern)) ? match[1].str() : "";
}

std::string driver(const std::string& mode) {
  std::ostringstream s;
  s << "PYTHONPATH=python '" << kPython << "' tests/cpp/link_drivers/lcm_link_driver.py " << mode << " '"
    << HANDOFF_RUNTIME_EXE << "' config/runtime/sim.yaml $LOG/runtime.txt\n"
    << "cat $LOG/runtime.txt\n";
  return s.str();
}

bool prerequisites(std::string* why) {
  if (!namespaces_available()) *why = "user/network namespaces unavailable (unshare -rn)";
  else if (!binaries_built()) *why = "build handoff-runtime and handoff-sim-bridge first";
  else if (!std::filesystem::exists(kPython)) *why = "no .venv (scripts/setup.sh)";
  else return true;
  return false;
}

TEST(LinkProcesses, LockstepPlannersOperatorAndStatesOverLcm) {
  std::string why;
  if (!prerequisites(&why)) GTEST_SKIP() << why;
  int code = 0;
  const std::string out = test::run_in_namespace(driver("lockstep"), &code, "link_lockstep");
  ASSERT_EQ(code, 0) << out;
  const std::string result = find(out, "RESULT (.*)");
  ASSERT_FALSE(result.empty()) << out;
  auto field = [&](const std::string& section, const std::string& key) {
    return find(result, "\"" + section + "\": \\{[^}]*\"" + key + "\": ([-0-9.e]+)");
  };
  // Two planners, opposite signs, and a flooder: the first planner keeps the command.
  EXPECT_DOUBLE_EQ(std::stod(field("two_planners", "vx")), 0.3) << result;
  // (UDP may drop part of the flood before the runtime reads it.)
  EXPECT_GE(std::stoi(field("two_planners", "other")), 59) << result;
  EXPECT_NE(out.find("planner source 1 seq 1 locked"), std::string::npos) << out;
  EXPECT_NE(out.find("command from planner source 2 refused: source 1 holds the lock"), std::string::npos) << out;
  EXPECT_NE(out.find("event=command_refused kind=other_source"), std::string::npos) << out;
  EXPECT_NE(out.find("suppressed="), std::string::npos) << out;
  // A replayed seq of the locked planner: refused, the command stays.
  EXPECT_EQ(field("replayed_seq", "order"), "1") << result;
  EXPECT_DOUBLE_EQ(std::stod(field("replayed_seq", "vx")), 0.3) << result;
  // The bridge's re-send of the state being answered is answered again, no fault.
  EXPECT_NE(result.find("\"resend_answered\": true"), std::string::npos) << result;
  // A replayed operator request (10 s stale) does nothing but a refusal event.
  EXPECT_EQ(field("after_stale_operator", "mode"), "1") << result;   // still STAND_UP
  EXPECT_EQ(field("after_stale_operator", "operator_refused"), "1") << result;
  EXPECT_NE(result.find("refused: operator damp from source 0: stale"), std::string::npos) << result;
  // A replayed reset (its seq already used) leaves the e-stop; a fresh one clears it.
  EXPECT_EQ(field("after_replayed_reset", "mode"), "3") << result;
  EXPECT_EQ(field("after_replayed_reset", "operator_refused"), "2") << result;
  EXPECT_NE(result.find("refused: operator reset from source 0: out of order"), std::string::npos) << result;
  EXPECT_EQ(field("after_reset", "mode"), "0") << result;
  // A backwards tick after the restart: a link fault, DAMP.
  EXPECT_EQ(field("after_backwards", "mode"), "3") << result;
  EXPECT_GE(std::stoi(field("after_backwards", "states_refused")), 1) << result;
  EXPECT_NE(out.find("robot link fault: robot state tick went backwards"), std::string::npos) << out;
  EXPECT_NE(result.find("STAND_UP\", \"to\": \"DAMP\", \"reason\": \"robot state tick went backwards"),
            std::string::npos)
      << result;
  EXPECT_NE(result.find("\"rc\": 0"), std::string::npos) << result;
}

TEST(LinkProcesses, FreeRunningReplayedStatesDamp) {
  std::string why;
  if (!prerequisites(&why)) GTEST_SKIP() << why;
  int code = 0;
  const std::string out = test::run_in_namespace(driver("free"), &code, "link_free");
  ASSERT_EQ(code, 0) << out;
  const std::string result = find(out, "RESULT (.*)");
  ASSERT_FALSE(result.empty()) << out;
  EXPECT_EQ(find(result, "\"before_replay\": \\{[^}]*\"mode\": ([0-9])"), "1") << result;  // standing up
  EXPECT_EQ(find(result, "\"after_replay\": \\{[^}]*\"mode\": ([0-9])"), "3") << result;   // damped
  EXPECT_NE(out.find("robot state tick does not advance"), std::string::npos) << out;
  EXPECT_NE(result.find("\"to\": \"DAMP\", \"reason\": \"robot state tick does not advance"), std::string::npos)
      << result;
}

TEST(LinkProcesses, DelayedStreamDampsInFreeRunning) {
  std::string why;
  if (!prerequisites(&why)) GTEST_SKIP() << why;
  std::ostringstream s;
  // The runtime listens first (as `handoff sim` starts them): a stream delayed from its
  // very first state has no earlier, faster state to be judged against.
  s << "'" << HANDOFF_RUNTIME_EXE << "' --config config/runtime/sim.yaml --auto-start >$LOG/runtime.txt 2>&1 &\n"
    << "RUNTIME=$!\nsleep 1.5\n"
    << "'" << HANDOFF_SIM_BRIDGE_EXE << "' --scene '" << HANDOFF_SCENE_XML
    << "' --robot config/robots/g1_29dof.yaml --config config/runtime/sim.yaml --band --duration 2 --delay-ms 100"
    << " >$LOG/bridge.txt 2>&1 &\nBRIDGE=$!\nwait $BRIDGE\nkill -TERM $RUNTIME; wait $RUNTIME; echo runtime_rc=$?\ncat $LOG/runtime.txt\n";
  int code = 0;
  const std::string out = test::run_in_namespace(s.str(), &code, "link_delay");
  ASSERT_EQ(code, 0) << out;
  EXPECT_EQ(find(out, "runtime_rc=(\\d+)"), "0") << out;
  EXPECT_TRUE(out.find("robot state tick does not advance") != std::string::npos ||
              out.find("robot state lags") != std::string::npos)
      << out;
  EXPECT_NE(out.find("STAND_UP -> DAMP (robot state"), std::string::npos) << out;
  EXPECT_EQ(out.find("-> POLICY"), std::string::npos) << out;
}

TEST(LinkProcesses, SecondLowstateWriterDampsOverDds) {
  std::string why;
  if (!prerequisites(&why)) GTEST_SKIP() << why;
  std::ostringstream s;
  const std::string bridge = std::string("'") + HANDOFF_SIM_BRIDGE_EXE + "' --scene '" + HANDOFF_SCENE_XML +
                             "' --robot config/robots/g1_29dof.yaml --config config/runtime/sim_dds.yaml --transport dds"
                             " --band";
  s << bridge << " --duration 5 >$LOG/bridge.txt 2>&1 &\nBRIDGE=$!\n"
    << "'" << HANDOFF_RUNTIME_EXE << "' --config config/runtime/sim_dds.yaml --auto-start >$LOG/runtime.txt 2>&1 &\n"
    << "RUNTIME=$!\nsleep 2.5\n"
    << bridge << " --duration 1 >$LOG/second.txt 2>&1\n"
    << "wait $BRIDGE\nkill -TERM $RUNTIME; wait $RUNTIME; echo runtime_rc=$?\ncat $LOG/runtime.txt\n";
  int code = 0;
  const std::string out = test::run_in_namespace(s.str(), &code, "link_dds");
  ASSERT_EQ(code, 0) << out;
  EXPECT_EQ(find(out, "runtime_rc=(\\d+)"), "0") << out;
  // The writer count finds it; its states' ticks, interleaved with the robot's, usually
  // go backwards first. On a loaded machine the stand-up may not be over when the second
  // writer starts: damping out of STAND_UP is the same reaction.
  EXPECT_NE(out.find("robot link fault: another process publishes rt/lowstate"), std::string::npos) << out;
  EXPECT_TRUE(std::regex_search(out, std::regex("(STAND_UP|POLICY) -> DAMP \\((another process publishes "
                                                "rt/lowstate|robot state tick went backwards)")))
      << out;
}

}  // namespace
}  // namespace handoff
