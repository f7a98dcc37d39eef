#include "safety/remote_map.hpp"

namespace handoff {

const std::array<const char*, kRemoteButtonCount> kRemoteButtonNamesInBitOrder = {
    "R1", "L1", "start", "select", "R2", "L2", "F1", "F2", "A", "B", "X", "Y", "up", "right", "down", "left"};

const char* to_string(RemoteAction action) {
  switch (action) {
    case RemoteAction::kStand: return "stand";
    case RemoteAction::kPolicy: return "policy";
    case RemoteAction::kDamp: return "damp";
    case RemoteAction::kReset: return "reset";
    case RemoteAction::kCount: break;
  }
  return "?";
}

int remote_button_bit(const std::string& name) {
  for (int i = 0; i < kRemoteButtonCount; ++i) {
    if (name == kRemoteButtonNamesInBitOrder[i]) return i;
  }
  return -1;
}

std::string describe_buttons(uint16_t mask) {
  std::string out;
  for (int i = 0; i < kRemoteButtonCount; ++i) {
    if (mask & (1u << i)) {
      if (!out.empty()) out += "+";
      out += kRemoteButtonNamesInBitOrder[i];
    }
  }
  return out.empty() ? "none" : out;
}

std::string validate(const RemoteMapConfig& config) {
  for (int a = 0; a < kRemoteActionCount; ++a) {
    for (int b = a + 1; b < kRemoteActionCount; ++b) {
      const uint16_t shared = config.masks[a] & config.masks[b];
      if (shared) {
        return std::string("'") + to_string(static_cast<RemoteAction>(a)) + "' and '" +
               to_string(static_cast<RemoteAction>(b)) + "' share " + describe_buttons(shared) +
               " (a button may serve one action only)";
      }
    }
  }
  const uint16_t policy = config.masks[static_cast<int>(RemoteAction::kPolicy)];
  if (policy != 0 && __builtin_popcount(policy) != 2) {
    return "'policy' must be a chord of exactly two buttons (got " + describe_buttons(policy) + ")";
  }
  if (config.enabled && config.masks[static_cast<int>(RemoteAction::kDamp)] == 0) {
    return "'damp' needs a button when the remote is enabled (it is the remote's e-stop)";
  }
  return "";
}

bool RemoteMap::update(uint16_t buttons, RemoteAction* action) {
  if (!config_.enabled) return false;
  const uint16_t previous = previous_;
  previous_ = buttons;
  if (!have_baseline_) {
    have_baseline_ = true;
    return false;
  }
  bool fired = false;
  // Damp first: it wins over anything completing on the same sample.
  static constexpr RemoteAction kOrder[] = {RemoteAction::kDamp, RemoteAction::kReset, RemoteAction::kStand,
                                            RemoteAction::kPolicy};
  for (RemoteAction candidate : kOrder) {
    const uint16_t mask = config_.masks[static_cast<int>(candidate)];
    if (mask == 0) continue;
    const bool now = (buttons & mask) == mask;
    const bool before = (previous & mask) == mask;
    if (now && !before) {
      *action = candidate;
      fired = true;
      break;
    }
  }
  return fired;
}

OperatorRequest RemoteMap::request_for(RemoteAction action, SafetyMode mode) {
  switch (action) {
    case RemoteAction::kStand: return mode == SafetyMode::kPolicy ? OperatorRequest::kStop : OperatorRequest::kStart;
    case RemoteAction::kPolicy: return OperatorRequest::kPolicy;
    case RemoteAction::kDamp: return OperatorRequest::kEstop;
    case RemoteAction::kReset: return OperatorRequest::kReset;
    case RemoteAction::kCount: break;
  }
  return OperatorRequest::kDamp;
}

}  // namespace handoff
