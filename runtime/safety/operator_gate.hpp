// Which LCM operator requests count. A request must be fresh: its utime within
// controller.operator.max_request_age_s of the robot's clock (the latest robot
// state's sender time) or of the runtime's own clock (what its telemetry carries),
// so a log replayed later cannot start the robot. And per sender (operator_t.source)
// its seq must increase: the first request of a sender sets the start. Refusals are
// counted; the caller records each as a safety event. No allocation in check().
#pragma once

#include <array>
#include <cstdint>

#include "controller/controller.hpp"

namespace handoff {

enum class OperatorVerdict : int8_t { kAccepted, kStale, kOutOfOrder };

class OperatorGate {
 public:
  void configure(const OperatorGateConfig& config);
  void reset();

  // robot_ns < 0: no robot state yet (only the own clock can vouch for the request).
  OperatorVerdict check(int64_t source, int64_t seq, int64_t request_ns, int64_t robot_ns, int64_t own_ns);
  const char* reason() const { return reason_; }
  int64_t refused() const { return refused_; }

 private:
  struct Sender {
    bool used = false;
    int64_t source = 0, last_seq = 0, last_use = 0;
  };
  OperatorGateConfig config_{};
  std::array<Sender, 16> senders_{};  // the least recently used is forgotten first
  int64_t uses_ = 0, refused_ = 0;
  char reason_[200] = {};
};

}  // namespace handoff
