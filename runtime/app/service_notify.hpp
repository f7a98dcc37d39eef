// The systemd notification protocol without libsystemd: datagrams of "KEY=VALUE"
// lines to the AF_UNIX socket named by $NOTIFY_SOCKET (a path, or '@' for the
// abstract namespace). READY=1 once the robot link is up, WATCHDOG=1 from the control
// loop at half of $WATCHDOG_USEC (when $WATCHDOG_PID is unset or ours), RELOADING=1 /
// READY=1 around a SIGHUP reload, STOPPING=1 on shutdown. Without $NOTIFY_SOCKET
// every call is a no-op. Sends never block (MSG_DONTWAIT) and never allocate.
#pragma once

#include <sys/socket.h>
#include <sys/un.h>

#include <cstdint>

namespace handoff::service {

class SdNotifier {
 public:
  SdNotifier() = default;
  ~SdNotifier();
  SdNotifier(const SdNotifier&) = delete;
  SdNotifier& operator=(const SdNotifier&) = delete;

  // Reads NOTIFY_SOCKET, WATCHDOG_USEC, WATCHDOG_PID. Returns false (and stays
  // disabled) when there is no usable socket; `error` then says why if it was set.
  bool open_from_environment(const char** error);

  bool enabled() const { return fd_ >= 0; }
  int64_t watchdog_interval_ns() const { return watchdog_ns_; }  // 0: no watchdog

  bool send(const char* text);  // raw "KEY=VALUE\n..." state
  bool ready(const char* status = nullptr);
  bool reloading(int64_t monotonic_ns);
  bool stopping();
  // From the loop, every tick: sends WATCHDOG=1 when half the interval has passed.
  void watchdog(int64_t now_ns) {
    if (watchdog_ns_ > 0 && now_ns >= next_watchdog_ns_) {
      send("WATCHDOG=1");
      next_watchdog_ns_ = now_ns + watchdog_ns_ / 2;
    }
  }

 private:
  int fd_ = -1;
  sockaddr_un addr_{};
  socklen_t addr_len_ = 0;
  int64_t watchdog_ns_ = 0;
  int64_t next_watchdog_ns_ = 0;
};

}  // namespace handoff::service
