#include "service.hpp"

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>

#include "controller/controller.hpp"
#include "loop/rate_loop.hpp"
#include "common/log.hpp"

namespace handoff::service {

std::atomic<bool> g_stop_requested{false};
std::atomic<int> g_stop_signal{0};
std::atomic<bool> g_reload_requested{false};

namespace {

void on_stop_signal(int signal_number) {
  g_stop_signal.store(signal_number);
  g_stop_requested.store(true);
}

void on_hangup(int) { g_reload_requested.store(true); }

struct Percentiles {
  double p50 = 0, p99 = 0, p999 = 0, max = 0, mean = 0;
  size_t n = 0;
};

Percentiles percentiles(std::vector<int64_t> values, size_t count) {
  Percentiles p;
  values.resize(count);
  p.n = count;
  if (count == 0) return p;
  std::sort(values.begin(), values.end());
  auto at = [&](double q) {  // nearest-rank
    const size_t i = std::min(count - 1, static_cast<size_t>(std::ceil(q * count)) - (q > 0 ? 1 : 0));
    return values[i] / 1e3;
  };
  p.p50 = at(0.5);
  p.p99 = at(0.99);
  p.p999 = at(0.999);
  p.max = values.back() / 1e3;
  double sum = 0;
  for (size_t i = 0; i < count; ++i) sum += values[i];
  p.mean = sum / count / 1e3;
  return p;
}

std::string json(const Percentiles& p) {
  char text[256];
  std::snprintf(text, sizeof(text), "{\"n\": %zu, \"p50\": %.3f, \"p99\": %.3f, \"p999\": %.3f, \"max\": %.3f, \"mean\": %.3f}",
                p.n, p.p50, p.p99, p.p999, p.max, p.mean);
  return text;
}

}  // namespace

void install_signal_handlers() {
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  struct sigaction hangup {};
  hangup.sa_handler = on_hangup;
  sigemptyset(&hangup.sa_mask);
  hangup.sa_flags = SA_RESTART;
  sigaction(SIGHUP, &hangup, nullptr);
}

LatencyRecorder::LatencyRecorder(size_t capacity) : latency_ns_(capacity, 0), period_ns_(capacity, 0) {}

std::string LatencyRecorder::finish(const std::string& path, const std::string& transport, bool lockstep,
                                    double rate_hz) {
  const Percentiles latency = percentiles(latency_ns_, latency_count_);
  // Writer period jitter: |period - nominal|.
  const int64_t nominal_ns = std::llround(1e9 / rate_hz);
  std::vector<int64_t> jitter(period_count_);
  for (size_t i = 0; i < period_count_; ++i) jitter[i] = std::llabs(period_ns_[i] - nominal_ns);
  const Percentiles period = percentiles(period_ns_, period_count_);
  const Percentiles jit = percentiles(jitter, period_count_);
  if (!path.empty()) {
    std::ofstream out(path);
    out << "{\n \"transport\": \"" << transport << "\",\n \"lockstep\": " << (lockstep ? "true" : "false")
        << ",\n \"rate_hz\": " << rate_hz << ",\n \"units\": \"us\",\n \"state_to_command\": " << json(latency)
        << ",\n \"writer_period\": " << json(period) << ",\n \"writer_jitter\": " << json(jit) << "\n}\n";
  }
  char line[512];
  std::snprintf(line, sizeof(line),
                "latency state_to_command_us p50=%.1f p99=%.1f p999=%.1f max=%.1f n=%zu "
                "writer_jitter_us p50=%.1f p99=%.1f p999=%.1f max=%.1f n=%zu",
                latency.p50, latency.p99, latency.p999, latency.max, latency.n, jit.p50, jit.p99, jit.p999, jit.max,
                jit.n);
  return line;
}

Service::Service(std::string config_path, std::optional<std::string> robot_override,
                 std::optional<std::string> policy_override)
    : config_path_(std::move(config_path)),
      robot_override_(std::move(robot_override)),
      policy_override_(std::move(policy_override)) {}

void Service::start(const CheckedFile& checked) {
  settings_ = reloadable_settings(checked.file);
  logging::set_level(settings_.log_level);
  running_ = checked.flat;
  const char* error = nullptr;
  if (notifier_.open_from_environment(&error)) {
    HLOG_INFO("systemd notification socket open watchdog_usec=%lld",
              static_cast<long long>(notifier_.watchdog_interval_ns() / 1000));
  } else if (error) {
    HLOG_WARN("systemd notification disabled: %s", error);
  }
}

void Service::link_up(const std::string& status) {
  if (ready_sent_) return;
  ready_sent_ = true;
  if (notifier_.enabled()) {
    notifier_.ready(status.c_str());
    HLOG_NOTICE("ready: %s (sd_notify READY=1)", status.c_str());
  }
}

void Service::poll_reload(Controller& controller) {
  if (!reloader_.busy()) {
    g_reload_requested.store(false);
    HLOG_NOTICE("SIGHUP: reloading %s", config_path_.c_str());
    notifier_.reloading(handoff::monotonic_ns());
    reloader_.start(config_path_, running_, robot_override_, policy_override_);
    return;
  }
  if (!reloader_.ready()) return;
  ReloadPlan plan = reloader_.take();
  ++reloads_;
  if (!plan.ok) {
    HLOG_ERR("reload rejected, running settings kept: %s", plan.error.c_str());
  } else {
    for (const std::string& line : plan.ignored) {
      HLOG_WARN("reload: not reloadable, restart to apply; running value kept %s", line.c_str());
    }
    for (const std::string& line : plan.applied) HLOG_NOTICE("reload: applied %s", line.c_str());
    // Apply only the reloadable settings; the rest of the running file stays as it was.
    controller.set_command_timing(plan.settings.command_timeout_s, plan.settings.command_decay_s);
    logging::set_level(plan.settings.log_level);
    settings_ = plan.settings;
    for (const std::string& key : kReloadableKeys) {
      const auto it = plan.flat.find(key);
      if (it == plan.flat.end()) running_.erase(key);
      else running_[key] = it->second;
    }
    HLOG_NOTICE("reload done applied=%zu ignored=%zu", plan.applied.size(), plan.ignored.size());
  }
  if (ready_sent_) notifier_.send("READY=1");
}

}  // namespace handoff::service
