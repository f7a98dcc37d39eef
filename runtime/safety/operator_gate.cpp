#include "safety/operator_gate.hpp"

#include <cmath>
#include <cstdio>

namespace handoff {

void OperatorGate::configure(const OperatorGateConfig& config) {
  config_ = config;
  refused_ = 0;
  reset();
}

void OperatorGate::reset() {
  senders_.fill(Sender{});
  uses_ = 0;
  reason_[0] = '\0';
}

OperatorVerdict OperatorGate::check(int64_t source, int64_t seq, int64_t request_ns, int64_t robot_ns,
                                    int64_t own_ns) {
  // In double: a sender-supplied time may be anything (no signed overflow).
  auto age_s = [&](int64_t clock_ns) {
    return std::abs(static_cast<double>(clock_ns) - static_cast<double>(request_ns)) * 1e-9;
  };
  const double robot_age = robot_ns >= 0 ? age_s(robot_ns) : INFINITY;
  const double own_age = age_s(own_ns);
  if (!(robot_age <= config_.max_request_age_s) && !(own_age <= config_.max_request_age_s)) {
    ++refused_;
    std::snprintf(reason_, sizeof(reason_),
                  "stale: utime %.3f s is %.3f s from the robot's clock > %.3f s "
                  "(controller.operator.max_request_age_s; a replayed log?)",
                  static_cast<double>(request_ns) * 1e-9, robot_ns >= 0 ? robot_age : own_age,
                  config_.max_request_age_s);
    return OperatorVerdict::kStale;
  }
  Sender* sender = nullptr;
  Sender* oldest = &senders_[0];
  for (Sender& s : senders_) {
    if (s.used && s.source == source) sender = &s;
    if (!s.used || (oldest->used && s.last_use < oldest->last_use)) oldest = &s;
  }
  if (sender != nullptr && seq <= sender->last_seq) {
    ++refused_;
    std::snprintf(reason_, sizeof(reason_), "out of order: seq %lld after %lld from operator source %lld",
                  static_cast<long long>(seq), static_cast<long long>(sender->last_seq),
                  static_cast<long long>(source));
    return OperatorVerdict::kOutOfOrder;
  }
  if (sender == nullptr) {
    sender = oldest;
    sender->used = true;
    sender->source = source;
  }
  sender->last_seq = seq;
  sender->last_use = ++uses_;
  return OperatorVerdict::kAccepted;
}

}  // namespace handoff
