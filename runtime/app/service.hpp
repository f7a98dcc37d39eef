// handoff-runtime as a managed service: the signal flags (SIGINT/SIGTERM stop,
// SIGHUP reload), systemd notification (READY once the robot link is up, the
// watchdog from the loop), the between-ticks reload, and the optional latency
// recorder behind --latency-out (LowState received -> LowCmd sent, writer period).
#pragma once

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "service_config.hpp"
#include "service_notify.hpp"

namespace handoff {
class Controller;
}

namespace handoff::service {

// Set by the signal handlers (install_signal_handlers()).
extern std::atomic<bool> g_stop_requested;
extern std::atomic<int> g_stop_signal;
extern std::atomic<bool> g_reload_requested;
void install_signal_handlers();

// Receive -> send latency and the command writer's period, in preallocated arrays.
class LatencyRecorder {
 public:
  explicit LatencyRecorder(size_t capacity = 1 << 20);
  void state_received(int64_t rx_ns) { rx_ns_ = rx_ns; }
  // After a command was published: one latency sample per state (its first answer)
  // and one writer period per send.
  void command_sent(int64_t tx_ns) {
    if (rx_ns_ > 0 && rx_ns_ != last_rx_ns_ && latency_count_ < latency_ns_.size()) {
      latency_ns_[latency_count_++] = tx_ns - rx_ns_;
      last_rx_ns_ = rx_ns_;
    }
    if (last_tx_ns_ > 0 && period_count_ < period_ns_.size()) period_ns_[period_count_++] = tx_ns - last_tx_ns_;
    last_tx_ns_ = tx_ns;
  }
  // Writes JSON to `path` and returns a one-line summary (key=value).
  std::string finish(const std::string& path, const std::string& transport, bool lockstep, double rate_hz);

 private:
  std::vector<int64_t> latency_ns_, period_ns_;
  size_t latency_count_ = 0, period_count_ = 0;
  int64_t rx_ns_ = 0, last_rx_ns_ = 0, last_tx_ns_ = 0;
};

class Service {
 public:
  Service(std::string config_path, std::optional<std::string> robot_override,
          std::optional<std::string> policy_override);

  // The running file: its reloadable settings (applied to the logger) and what a reload diffs against.
  void start(const CheckedFile& checked);
  // Once: the robot link is up (first state) -> READY=1.
  void link_up(const std::string& status);
  // Between ticks (every tick / wait): watchdog, and a pending SIGHUP reload.
  void between_ticks(int64_t now_ns, Controller& controller) {
    notifier_.watchdog(now_ns);
    if (g_reload_requested.load(std::memory_order_relaxed) || reloader_.busy()) poll_reload(controller);
  }
  void stopping() { notifier_.stopping(); }

  const ReloadableSettings& settings() const { return settings_; }
  int64_t status_interval_ns() const { return static_cast<int64_t>(settings_.status_interval_s * 1e9); }
  SdNotifier& notifier() { return notifier_; }
  int64_t reloads() const { return reloads_; }

 private:
  void poll_reload(Controller& controller);

  std::string config_path_;
  std::optional<std::string> robot_override_, policy_override_;
  FlatConfig running_;
  ReloadableSettings settings_;
  SdNotifier notifier_;
  Reloader reloader_;
  bool ready_sent_ = false;
  int64_t reloads_ = 0;
};

}  // namespace handoff::service
