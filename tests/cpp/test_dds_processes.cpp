// handoff-sim-bridge --transport dds and handoff-runtime over the robot's DDS link,
// inside a private network namespace (`unshare -rn`, loopback only; the config pins
// interface lo, no multicast, peer 127.0.0.1): nothing reaches the host network.
// LCM (planner/operator/telemetry) runs on the namespace's own multicast route.
#include <gtest/gtest.h>

#include "process_support.hpp"

#include <sys/wait.h>
#include <unistd.h>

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
  return test::run_in_namespace(body, exit_code, "dds_ns");
}

std::string script(bool lockstep, double duration) {
  std::ostringstream s;
  const char* mode = lockstep ? " --lockstep" : "";
  s << "'" << HANDOFF_SIM_BRIDGE_EXE << "' --scene '" << HANDOFF_SCENE_XML
    << "' --robot config/robots/g1_29dof.yaml --config config/runtime/sim_dds.yaml --transport dds" << mode
    << " --band --duration " << duration << " --reply-timeout 20 >$LOG/bridge.txt 2>&1 &\n"
    << "BRIDGE=$!\n"
    << "'" << HANDOFF_RUNTIME_EXE << "' --config config/runtime/sim_dds.yaml" << mode
    << " --auto-start >$LOG/runtime.txt 2>&1 &\n"
    << "RUNTIME=$!\n"
    << "wait $BRIDGE; echo \"bridge_rc=$?\"\n"
    << "kill -TERM $RUNTIME; wait $RUNTIME; echo \"runtime_rc=$?\"\n"
    << "cat $LOG/bridge.txt $LOG/runtime.txt\n";
  return s.str();
}

std::string find(const std::string& text, const std::string& pattern) {
  std::smatch match;
  return std::regex_search(text, match, std::regex(pattern)) ? match[1].str() : "";
}

}  // namespace

TEST(DdsProcesses, LockstepOverDdsIsDeterministicAndCrcClean) {
  if (!namespaces_available()) GTEST_SKIP() << "user/network namespaces unavailable (unshare -rn)";
  if (!binaries_built()) GTEST_SKIP() << "build handoff-runtime and handoff-sim-bridge first";
  int code = 0;
  const std::string first = run_in_namespace(script(true, 2.0), &code);
  ASSERT_EQ(code, 0) << first;
  EXPECT_EQ(find(first, "bridge_rc=(\\d+)"), "0") << first;
  EXPECT_EQ(find(first, "runtime_rc=(\\d+)"), "0") << first;
  EXPECT_NE(first.find("first LowState: mode_machine 5 as configured"), std::string::npos) << first;
  // One LowCmd per tick. A runtime that starts late answers the bridge's re-sent first
  // state a second time; the bridge counts that reply as stale and ignores it.
  const int commands = std::stoi(find(first, "commands (\\d+), stale"));
  const int stale = std::stoi(find(first, "stale (\\d+)"));
  EXPECT_EQ(commands - stale, 1000) << first;
  EXPECT_LE(stale, 2) << first;
  EXPECT_EQ(find(first, "dropped (\\d+)"), "0") << first;             // every CRC valid
  EXPECT_EQ(find(first, "without their command\\)"), "") << first;
  const std::string checksum = find(first, "checksum ([-0-9.e+]+)");
  ASSERT_FALSE(checksum.empty()) << first;
  const double z = std::stod(find(first, "pelvis \\([-0-9.]+, [-0-9.]+, ([-0-9.]+)\\)"));
  EXPECT_GT(z, 0.6) << first;  // standing on the band, not collapsed

  const std::string second = run_in_namespace(script(true, 2.0), &code);
  EXPECT_EQ(find(second, "checksum ([-0-9.e+]+)"), checksum) << second;
}

TEST(DdsProcesses, FreeRunningOverDds) {
  if (!namespaces_available()) GTEST_SKIP() << "user/network namespaces unavailable (unshare -rn)";
  if (!binaries_built()) GTEST_SKIP() << "build handoff-runtime and handoff-sim-bridge first";
  int code = 0;
  const std::string out = run_in_namespace(script(false, 3.0), &code);
  ASSERT_EQ(code, 0) << out;
  EXPECT_EQ(find(out, "bridge_rc=(\\d+)"), "0") << out;
  EXPECT_EQ(find(out, "runtime_rc=(\\d+)"), "0") << out;
  EXPECT_NE(out.find("STAND_UP -> POLICY"), std::string::npos) << out;
  EXPECT_GT(std::stoi(find(out, "commands (\\d+), stale")), 500) << out;
  EXPECT_EQ(find(out, "dropped (\\d+)\\n"), "0") << out;
}

}  // namespace handoff
