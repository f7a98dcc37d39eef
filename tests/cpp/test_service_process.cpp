// handoff-runtime as a service, end to end: the real binary against the sim bridge
// (free-running, LCM) inside a private network namespace (`unshare -rn`), with a fake
// systemd: NOTIFY_SOCKET is a Unix datagram socket this test binds (path sockets work
// across network namespaces). Checks READY=1 after the link is up, WATCHDOG=1 at half
// of WATCHDOG_USEC, a SIGHUP reload (applied key + ignored safety key, logged diff),
// SIGTERM -> damp and stop with exit 0, journald priority prefixes; and the start-up
// validation (exit 2, one line naming the file and the field).
#include <gtest/gtest.h>

#include "process_support.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace fs = std::filesystem;

using handoff::test::binaries_built;
using handoff::test::namespaces_available;
using handoff::test::run_shell;

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  for (size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size())) {
    text.replace(at, from.size(), to);
  }
  return text;
}

// A fake systemd notification socket collecting datagrams on a thread.
class FakeNotifySocket {
 public:
  explicit FakeNotifySocket(const std::string& path) : path_(path) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
    ::unlink(path.c_str());
    bound_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
    timeval tv{0, 100'000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
    thread_ = std::thread([this] {
      char buffer[4096];
      while (!stop_) {
        const ssize_t n = ::recv(fd_, buffer, sizeof(buffer), 0);
        if (n > 0) {
          std::lock_guard<std::mutex> lock(mutex_);
          messages_.emplace_back(buffer, static_cast<size_t>(n));
        }
      }
    });
  }
  ~FakeNotifySocket() {
    stop_ = true;
    thread_.join();
    ::close(fd_);
    ::unlink(path_.c_str());
  }
  bool bound() const { return bound_; }
  std::vector<std::string> messages() {
    std::lock_guard<std::mutex> lock(mutex_);
    return messages_;
  }

 private:
  std::string path_;
  int fd_ = -1;
  bool bound_ = false;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mutex_;
  std::vector<std::string> messages_;
};

int count_containing(const std::vector<std::string>& messages, const std::string& what) {
  int n = 0;
  for (const auto& m : messages) n += m.find(what) != std::string::npos;
  return n;
}

TEST(ServiceProcess, NotifyWatchdogReloadAndSigterm) {
  if (!binaries_built()) GTEST_SKIP() << "binaries not built";
  if (!namespaces_available()) GTEST_SKIP() << "user namespaces unavailable";
  const fs::path dir = fs::temp_directory_path() / ("handoff_service_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string config = (dir / "runtime.yaml").string();
  const std::string original = read_file(std::string(HANDOFF_SOURCE_DIR) + "/config/runtime/sim.yaml");
  std::ofstream(config) << original << "\nlog:\n  level: info\n  status_interval_s: 10\n";
  // The edited file the SIGHUP reads: one reloadable key, one safety key (ignored).
  std::string edited = replace_all(original, "command_timeout_s: 0.5", "command_timeout_s: 0.25");
  edited = replace_all(edited, "max_tilt_rad: 1.0", "max_tilt_rad: 0.7");
  ASSERT_NE(edited, original);
  std::ofstream((dir / "edited.yaml").string()) << edited << "\nlog:\n  level: debug\n  status_interval_s: 10\n";

  const std::string socket_path = (dir / "notify.sock").string();
  FakeNotifySocket notify(socket_path);
  ASSERT_TRUE(notify.bound());

  std::ostringstream script;
  script << "set -u\nip link set lo up && ip link set lo multicast on && ip route add 239.0.0.0/8 dev lo || exit 97\n"
         << "cd '" << HANDOFF_SOURCE_DIR << "'\n"
         << "'" << HANDOFF_SIM_BRIDGE_EXE << "' --scene '" << HANDOFF_SCENE_XML
         << "' --robot config/robots/g1_29dof.yaml --config config/runtime/sim.yaml --band --duration 40"
         << " >'" << dir.string() << "/bridge.txt' 2>&1 &\n"
         << "BRIDGE=$!\n"
         << "NOTIFY_SOCKET='" << socket_path << "' WATCHDOG_USEC=100000 '" << HANDOFF_RUNTIME_EXE << "' --config '"
         << config << "' --auto-start >'" << dir.string() << "/runtime.txt' 2>&1 &\n"
         << "RUNTIME=$!\n"
         // Start-up (ONNX load, LCM) takes seconds on a loaded machine: wait for READY.
         << "for i in $(seq 200); do grep -q 'ready:' '" << dir.string() << "/runtime.txt' && break; sleep 0.1; done\n"
         << "sleep 0.5\n"
         << "cp '" << dir.string() << "/edited.yaml' '" << config << "'\n"
         << "kill -HUP $RUNTIME\n"
         << "for i in $(seq 50); do grep -q 'reload done' '" << dir.string() << "/runtime.txt' && break; sleep 0.1; done\n"
         << "sleep 0.3\n"
         << "kill -TERM $RUNTIME; wait $RUNTIME; echo \"runtime_rc=$?\"\n"
         << "kill -TERM $BRIDGE; wait $BRIDGE\n";
  std::ofstream((dir / "run.sh").string()) << script.str();
  int rc = -1;
  const std::string out = run_shell("unshare -rn sh '" + (dir / "run.sh").string() + "'", &rc);
  const std::string runtime = read_file((dir / "runtime.txt").string());
  const std::vector<std::string> messages = notify.messages();
  fs::remove_all(dir);
  ASSERT_EQ(rc, 0) << out << runtime;
  EXPECT_NE(out.find("runtime_rc=0"), std::string::npos) << out << runtime;

  // systemd protocol: READY once, before any RELOADING; watchdog at ~20 Hz; stop notice.
  EXPECT_EQ(count_containing(messages, "READY=1\nSTATUS="), 1) << runtime;
  EXPECT_GE(count_containing(messages, "WATCHDOG=1"), 8) << runtime;
  EXPECT_EQ(count_containing(messages, "RELOADING=1\nMONOTONIC_USEC="), 1);
  EXPECT_EQ(count_containing(messages, "STOPPING=1"), 1);
  EXPECT_NE(runtime.find("ready: robot link up on HANDOFF_ROBOT_STATE"), std::string::npos) << runtime;

  // The reload: the diff is logged; safety keys stay.
  EXPECT_NE(runtime.find("<5>[runtime] reload: applied key=controller.command_timeout_s old=0.5 new=0.25"),
            std::string::npos) << runtime;
  EXPECT_NE(runtime.find("reload: applied key=log.level old=info new=debug"), std::string::npos) << runtime;
  EXPECT_NE(runtime.find("<4>[runtime] reload: not reloadable, restart to apply; running value kept "
                         "key=controller.safety.max_tilt_rad old=1.0 new=0.7"),
            std::string::npos) << runtime;
  EXPECT_NE(runtime.find("reload done applied=2 ignored=1"), std::string::npos) << runtime;

  // Orderly stop: damp on the signal, then exit 0.
  EXPECT_NE(runtime.find("-> DAMP (shutdown (signal)) event=safety"), std::string::npos) << runtime;
  EXPECT_NE(runtime.find("<5>[runtime] stopped:"), std::string::npos) << runtime;
  // Every runtime line carries a syslog priority prefix.
  std::istringstream lines(runtime);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("[runtime]", 0) == 0) ADD_FAILURE() << "line without priority: " << line;
  }
}

TEST(ServiceProcess, BadConfigExitsTwoNamingFileAndField) {
  if (!fs::exists(HANDOFF_RUNTIME_EXE)) GTEST_SKIP() << "runtime not built";
  const fs::path dir = fs::temp_directory_path() / ("handoff_service_cfg_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string original = read_file(std::string(HANDOFF_SOURCE_DIR) + "/config/runtime/sim.yaml");
  struct Case {
    std::string name, text, expect;
  };
  const std::vector<Case> cases = {
      {"unknown_top", original + "\nfoo: 1\n", "field 'foo': unknown field"},
      {"unknown_nested", replace_all(original, "cpu: -1", "cpus: -1"), "field 'loop.cpus': unknown field"},
      {"wrong_type", replace_all(original, "lockstep: false", "lockstep: 3"), "field 'transport.lockstep'"},
      {"missing_policy", replace_all(original, "holosoma_g1_walk.yaml", "missing.yaml"),
       "field 'policy': file not found"},
      {"bad_level", original + "\nlog:\n  level: chatty\n", "field 'log.level'"},
      {"bad_threshold", replace_all(original, "max_tilt_rad: 1.0", "max_tilt_rad: -1"),
       "field 'controller.safety.max_tilt_rad'"},
  };
  for (const Case& c : cases) {
    const std::string path = (dir / (c.name + ".yaml")).string();
    std::ofstream(path) << c.text;
    int rc = -1;
    const std::string out =
        run_shell("cd '" + std::string(HANDOFF_SOURCE_DIR) + "' && '" + HANDOFF_RUNTIME_EXE + "' --config '" + path + "'", &rc);
    EXPECT_EQ(rc, 2) << c.name << ": " << out;
    EXPECT_NE(out.find("<3>[runtime] configuration error: " + path + ": " + c.expect), std::string::npos)
        << c.name << ": " << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << c.name << ": " << out;
  }
  fs::remove_all(dir);
}

}  // namespace
