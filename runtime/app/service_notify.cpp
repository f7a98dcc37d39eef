#include "service_notify.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace handoff::service {

SdNotifier::~SdNotifier() {
  if (fd_ >= 0) ::close(fd_);
}

bool SdNotifier::open_from_environment(const char** error) {
  *error = nullptr;
  const char* path = std::getenv("NOTIFY_SOCKET");
  if (!path || !*path) return false;
  const size_t len = std::strlen(path);
  if ((path[0] != '/' && path[0] != '@') || len >= sizeof(addr_.sun_path)) {
    *error = "NOTIFY_SOCKET is not an absolute or abstract ('@') AF_UNIX path";
    return false;
  }
  addr_ = {};
  addr_.sun_family = AF_UNIX;
  std::memcpy(addr_.sun_path, path, len);
  if (path[0] == '@') addr_.sun_path[0] = '\0';
  addr_len_ = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + len + (path[0] == '@' ? 0 : 1));
  fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd_ < 0) {
    *error = "cannot create the notification socket";
    return false;
  }
  // The watchdog applies to us unless systemd named another process.
  const char* pid = std::getenv("WATCHDOG_PID");
  const bool ours = !pid || !*pid || std::strtol(pid, nullptr, 10) == static_cast<long>(::getpid());
  if (const char* usec = std::getenv("WATCHDOG_USEC"); usec && *usec && ours) {
    char* end = nullptr;
    const long long us = std::strtoll(usec, &end, 10);
    if (end != usec && *end == '\0' && us > 0) watchdog_ns_ = us * 1000;
  }
  return true;
}

bool SdNotifier::send(const char* text) {
  if (fd_ < 0) return false;
  const ssize_t n = ::sendto(fd_, text, std::strlen(text), MSG_DONTWAIT | MSG_NOSIGNAL,
                             reinterpret_cast<const sockaddr*>(&addr_), addr_len_);
  return n >= 0;
}

bool SdNotifier::ready(const char* status) {
  char text[256];
  std::snprintf(text, sizeof(text), "READY=1\nSTATUS=%s\nMAINPID=%ld", status ? status : "running",
                static_cast<long>(::getpid()));
  return send(text);
}

bool SdNotifier::reloading(int64_t monotonic_ns) {
  char text[96];
  std::snprintf(text, sizeof(text), "RELOADING=1\nMONOTONIC_USEC=%lld", static_cast<long long>(monotonic_ns / 1000));
  return send(text);
}

bool SdNotifier::stopping() { return send("STOPPING=1\nSTATUS=damping and stopping"); }

}  // namespace handoff::service
