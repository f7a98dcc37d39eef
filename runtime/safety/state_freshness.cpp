#include "safety/state_freshness.hpp"

#include <cstdio>

namespace handoff {

namespace {
constexpr double kBaselineCreep = 0.01;  // tolerated sender clock slowness (1 %)
}

void StateFreshness::configure(const LinkFreshnessConfig& config) {
  config_ = config;
  reset();
}

void StateFreshness::reset() {
  have_tick_ = have_offset_ = false;
  last_tick_ = 0;
  repeats_ = 0;
  backwards_run_ = false;
  baseline_ns_ = 0.0;
  last_receive_ns_ = 0;
  refused_ = 0;
  reason_[0] = '\0';
}

StateVerdict StateFreshness::judge_order(int64_t tick, bool* fault) {
  *fault = false;
  if (have_tick_ && tick == last_tick_) {
    ++refused_;
    ++repeats_;
    if (repeats_ == config_.max_repeated_states) {
      *fault = true;
      std::snprintf(reason_, sizeof(reason_),
                    "robot state tick does not advance: tick %lld received %d more times (controller.link."
                    "max_repeated_states %d): a stalled or replaying sender",
                    static_cast<long long>(tick), repeats_, config_.max_repeated_states);
    }
    return StateVerdict::kRepeated;
  }
  if (have_tick_ && tick < last_tick_) {
    ++refused_;
    *fault = !backwards_run_;
    backwards_run_ = true;
    std::snprintf(reason_, sizeof(reason_),
                  "robot state tick went backwards: tick %lld after %lld (a replayed or second sender)",
                  static_cast<long long>(tick), static_cast<long long>(last_tick_));
    return StateVerdict::kBackwards;
  }
  have_tick_ = true;
  last_tick_ = tick;
  repeats_ = 0;
  backwards_run_ = false;
  return StateVerdict::kFresh;
}

bool StateFreshness::judge_lag(int64_t tick, int64_t sender_ns, int64_t receive_ns) {
  // In double: the sender's clock may be anything (no signed overflow).
  const double offset = static_cast<double>(receive_ns) - static_cast<double>(sender_ns);
  if (!have_offset_) {
    have_offset_ = true;
    baseline_ns_ = offset;
  } else {
    baseline_ns_ += kBaselineCreep * static_cast<double>(receive_ns - last_receive_ns_);
    if (offset < baseline_ns_) baseline_ns_ = offset;
  }
  last_receive_ns_ = receive_ns;
  const double lag_s = (offset - baseline_ns_) * 1e-9;
  if (!(lag_s > config_.max_state_lag_s)) return false;
  ++refused_;
  std::snprintf(reason_, sizeof(reason_),
                "robot state lags: tick %lld arrived %.3f s later than the stream's best > %.3f s "
                "(controller.link.max_state_lag_s): a delayed or replayed stream",
                static_cast<long long>(tick), lag_s, config_.max_state_lag_s);
  // Judged once: the late stream is the new baseline, so a run of late states is one fault.
  baseline_ns_ = offset;
  return true;
}

bool StateFreshness::backwards(int64_t tick, int64_t last_tick) {
  if (last_tick < 0 || tick >= last_tick) return false;
  ++refused_;
  std::snprintf(reason_, sizeof(reason_),
                "robot state tick went backwards: tick %lld after %lld (a replayed or second sender)",
                static_cast<long long>(tick), static_cast<long long>(last_tick));
  return true;
}

}  // namespace handoff
