// The two executables over real udpm LCM, each run inside a private network namespace
// the test creates (`unshare -rn`: its own loopback and multicast route), so nothing
// touches the host's interfaces or routes and nothing is published on the host
// network. Skipped where user namespaces are unavailable.
#include <gtest/gtest.h>

#include "process_support.hpp"

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

namespace handoff {
namespace {

using test::binaries_built;
using test::namespaces_available;

std::string run_in_namespace(const std::string& body, int* exit_code) {
  return test::run_in_namespace(body, exit_code, "ns");
}

// Built with a stream: GCC 12 reports a false -Wrestrict on chained std::string `+`.
std::string lockstep_run_script() {
  std::ostringstream script;
  script << "'" << HANDOFF_SIM_BRIDGE_EXE << "' --scene '" << HANDOFF_SCENE_XML
         << "' --robot config/robots/g1_29dof.yaml --config config/runtime/sim.yaml"
         << " --lockstep --band --duration 3 --reply-timeout 20 >$LOG/bridge.txt 2>&1 &\n"
         << "BRIDGE=$!\n"
         << "'" << HANDOFF_RUNTIME_EXE << "' --config config/runtime/sim.yaml --lockstep --auto-start"
         << " >$LOG/runtime.txt 2>&1 &\n"
         << "RUNTIME=$!\n"
         << "wait $BRIDGE; echo \"bridge_rc=$?\"\n"
         << "kill -TERM $RUNTIME; wait $RUNTIME; echo \"runtime_rc=$?\"\n"
         << "cat $LOG/bridge.txt $LOG/runtime.txt\n";
  return script.str();
}

std::string find(const std::string& text, const std::string& pattern) {
  std::smatch match;
  const std::regex re(pattern);
  return std::regex_search(text, match, re) ? match[1].str() : "";
}

TEST(SimLockstepProcesses, RuntimeAndBridgeAreDeterministicOverUdpm) {
  if (!namespaces_available()) GTEST_SKIP() << "user/network namespaces unavailable (unshare -rn)";
  if (!binaries_built()) GTEST_SKIP() << "build handoff-runtime and handoff-sim-bridge first";

  int code = 0;
  const std::string first = run_in_namespace(lockstep_run_script(), &code);
  ASSERT_EQ(code, 0) << first;
  EXPECT_EQ(find(first, "bridge_rc=(\\d+)"), "0") << first;
  EXPECT_EQ(find(first, "runtime_rc=(\\d+)"), "0") << first;
  EXPECT_NE(first.find("[runtime] PASSIVE -> STAND_UP (operator start)"), std::string::npos) << first;
  EXPECT_NE(first.find("STAND_UP -> POLICY"), std::string::npos) << first;
  EXPECT_EQ(find(first, "final state checksum \\S+ at tick (\\d+)"), "1500") << first;
  EXPECT_NE(first.find("dropped 0"), std::string::npos) << first;

  const std::string second = run_in_namespace(lockstep_run_script(), &code);
  ASSERT_EQ(code, 0) << second;
  const std::string checksum = find(first, "final state checksum (\\S+)");
  ASSERT_FALSE(checksum.empty()) << first;
  EXPECT_EQ(find(second, "final state checksum (\\S+)"), checksum) << second;
}

TEST(SimLockstepProcesses, ConfigErrorsExitWithCodeTwo) {
  if (!binaries_built()) GTEST_SKIP() << "build handoff-runtime first";
  if (!namespaces_available()) GTEST_SKIP() << "user/network namespaces unavailable (unshare -rn)";
  int code = 0;
  std::ostringstream script;
  script << "'" << HANDOFF_RUNTIME_EXE << "' --config config/runtime/sim.yaml --policy /nonexistent.yaml\n"
         << "echo \"runtime_rc=$?\"\n"
         << "'" << HANDOFF_RUNTIME_EXE << "' --bogus\n"
         << "echo \"args_rc=$?\"\n";
  const std::string out = run_in_namespace(script.str(), &code);
  EXPECT_EQ(find(out, "runtime_rc=(\\d+)"), "2") << out;
  EXPECT_EQ(find(out, "args_rc=(\\d+)"), "2") << out;
  EXPECT_NE(out.find("[runtime] "), std::string::npos) << out;
}

}  // namespace

}  // namespace handoff
