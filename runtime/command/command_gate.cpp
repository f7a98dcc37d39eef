#include "command/command_gate.hpp"

#include <algorithm>
#include <cmath>

namespace handoff {

void CommandGate::configure(const CommandSpec& spec, double timeout_s, double decay_s) {
  spec_ = spec;
  timeout_ns_ = static_cast<int64_t>(std::llround(timeout_s * 1e9));
  decay_ns_ = static_cast<int64_t>(std::llround(decay_s * 1e9));
  stats_ = {};
  reset();
}

void CommandGate::set_timing(double timeout_s, double decay_s) {
  timeout_ns_ = static_cast<int64_t>(std::llround(timeout_s * 1e9));
  decay_ns_ = static_cast<int64_t>(std::llround(decay_s * 1e9));
}

void CommandGate::reset() {
  has_command_ = false;
  last_time_ns_ = 0;
  last_ = spec_.hold;
  output_ = spec_.hold;
  decay_fraction_ = 1.0;
}

CommandStatus CommandGate::submit(const CommandVector& command, int64_t time_ns) {
  for (double value : command) {
    if (!std::isfinite(value)) {
      ++stats_.rejected;
      return CommandStatus::kRejected;
    }
  }
  bool clamped = false;
  for (int i = 0; i < kCommandDim; ++i) {
    const double value = std::clamp(command[i], spec_.ranges[i][0], spec_.ranges[i][1]);
    clamped |= value != command[i];
    last_[i] = value;
  }
  has_command_ = true;
  last_time_ns_ = time_ns;
  if (clamped) {
    ++stats_.clamped;
    return CommandStatus::kClamped;
  }
  ++stats_.accepted;
  return CommandStatus::kAccepted;
}

const CommandVector& CommandGate::current(int64_t time_ns) {
  if (!has_command_) {
    decay_fraction_ = 1.0;
    output_ = spec_.hold;
    return output_;
  }
  const int64_t age_ns = time_ns - last_time_ns_;
  if (age_ns <= timeout_ns_) {
    decay_fraction_ = 0.0;
  } else if (decay_ns_ <= 0) {
    decay_fraction_ = 1.0;
  } else {
    decay_fraction_ = std::min(1.0, static_cast<double>(age_ns - timeout_ns_) / static_cast<double>(decay_ns_));
  }
  for (int i = 0; i < kCommandDim; ++i) {
    output_[i] = last_[i] + decay_fraction_ * (spec_.hold[i] - last_[i]);
  }
  return output_;
}

}  // namespace handoff
