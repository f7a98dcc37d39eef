// Shared by the multi-process tests: the executables run inside a private user+network
// namespace the test creates (`unshare -rn`: its own loopback with a multicast route),
// so nothing touches the host's interfaces or routes or publishes on the host network.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace handoff::test {

inline bool namespaces_available() { return std::system("unshare -rn true >/dev/null 2>&1") == 0; }

inline bool binaries_built() {
  return std::filesystem::exists(HANDOFF_SIM_BRIDGE_EXE) && std::filesystem::exists(HANDOFF_RUNTIME_EXE);
}

// Runs a shell command; returns its combined stdout/stderr.
inline std::string run_shell(const std::string& command, int* exit_code) {
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  std::string output;
  char buffer[4096];
  while (pipe != nullptr && std::fgets(buffer, sizeof(buffer), pipe) != nullptr) output += buffer;
  const int status = pipe != nullptr ? pclose(pipe) : -1;
  *exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return output;
}

// Runs `body` as a shell script inside a fresh namespace, from the source dir, with $LOG
// a scratch folder (removed afterwards); returns the combined output.
inline std::string run_in_namespace(const std::string& body, int* exit_code, const std::string& tag = "ns") {
  const std::filesystem::path dir_path =
      std::filesystem::temp_directory_path() / ("handoff_" + tag + "_" + std::to_string(::getpid()));
  const std::string dir = dir_path.string();
  std::filesystem::create_directories(dir);
  const std::string script = dir + "/run.sh";
  std::ofstream(script) << "set -u\n"
                        << "ip link set lo up && ip link set lo multicast on && ip route add 239.0.0.0/8 dev lo || exit 97\n"
                        << "cd '" << HANDOFF_SOURCE_DIR << "'\n"
                        << "LOG='" << dir << "'\n"
                        << body;
  const std::string output = run_shell("unshare -rn sh '" + script + "'", exit_code);
  std::filesystem::remove_all(dir);
  return output;
}

}  // namespace handoff::test
