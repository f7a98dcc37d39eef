#include "command/planner_lock.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace handoff {

const char* to_string(PlannerVerdict verdict) {
  switch (verdict) {
    case PlannerVerdict::kAccepted: return "accepted";
    case PlannerVerdict::kLocked: return "locked";
    case PlannerVerdict::kOtherSource: return "other_source";
    case PlannerVerdict::kOutOfOrder: return "out_of_order";
    case PlannerVerdict::kRateLimited: return "rate_limited";
  }
  return "?";
}

void PlannerLock::configure(const PlannerLockConfig& config, double release_s) {
  config_ = config;
  set_release(release_s);
  stats_ = {};
  reset();
}

void PlannerLock::set_release(double release_s) {
  release_ns_ = static_cast<int64_t>(std::llround(std::max(0.0, release_s) * 1e9));
}

void PlannerLock::reset() {
  locked_ = false;
  source_ = 0;
  last_seq_ = 0;
  last_accept_ns_ = 0;
  tokens_ = 0.0;
  refill_ns_ = 0;
  previous_source_ = 0;
  had_previous_ = false;
}

PlannerVerdict PlannerLock::submit(int64_t source, int64_t seq, int64_t now_ns) {
  const bool released = locked_ && now_ns - last_accept_ns_ > release_ns_;
  if (!locked_ || released) {
    had_previous_ = locked_;
    previous_source_ = locked_ ? source_ : 0;
    previous_silence_s_ = locked_ ? static_cast<double>(now_ns - last_accept_ns_) * 1e-9 : 0.0;
    locked_ = true;
    source_ = source;
    last_seq_ = seq;
    last_accept_ns_ = now_ns;
    tokens_ = static_cast<double>(config_.burst) - 1.0;
    refill_ns_ = now_ns;
    if (had_previous_) {
      std::snprintf(reason_, sizeof(reason_), "planner source %lld seq %lld took over from source %lld (silent %.3f s)",
                    static_cast<long long>(source), static_cast<long long>(seq),
                    static_cast<long long>(previous_source_), previous_silence_s_);
    } else {
      std::snprintf(reason_, sizeof(reason_), "planner source %lld seq %lld locked", static_cast<long long>(source),
                    static_cast<long long>(seq));
    }
    return PlannerVerdict::kLocked;
  }
  if (source != source_) {
    ++stats_.commands_other_source;
    std::snprintf(reason_, sizeof(reason_),
                  "command from planner source %lld refused: source %lld holds the lock (%lld refused so far)",
                  static_cast<long long>(source), static_cast<long long>(source_),
                  static_cast<long long>(stats_.commands_other_source));
    return PlannerVerdict::kOtherSource;
  }
  const bool unnumbered = seq == 0 && last_seq_ == 0;
  if (!unnumbered && seq <= last_seq_) {
    ++stats_.commands_out_of_order;
    std::snprintf(reason_, sizeof(reason_),
                  "command from planner source %lld refused: seq %lld after %lld (replayed or reordered; %lld so far)",
                  static_cast<long long>(source), static_cast<long long>(seq), static_cast<long long>(last_seq_),
                  static_cast<long long>(stats_.commands_out_of_order));
    return PlannerVerdict::kOutOfOrder;
  }
  // Token bucket: `burst` commands at once, refilled at max_rate_hz.
  if (now_ns > refill_ns_) {
    tokens_ = std::min(static_cast<double>(config_.burst),
                       tokens_ + static_cast<double>(now_ns - refill_ns_) * 1e-9 * config_.max_rate_hz);
  }
  refill_ns_ = std::max(refill_ns_, now_ns);
  if (tokens_ < 1.0) {
    ++stats_.commands_rate_limited;
    std::snprintf(reason_, sizeof(reason_),
                  "command from planner source %lld rate-limited: above %.0f Hz + burst %d (%lld so far)",
                  static_cast<long long>(source), config_.max_rate_hz, config_.burst,
                  static_cast<long long>(stats_.commands_rate_limited));
    return PlannerVerdict::kRateLimited;
  }
  tokens_ -= 1.0;
  last_seq_ = seq;
  last_accept_ns_ = now_ns;
  return PlannerVerdict::kAccepted;
}

}  // namespace handoff
