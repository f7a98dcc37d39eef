#include "observation/gait_phase.hpp"

#include <cmath>
#include <numbers>

namespace handoff {

void GaitPhase::configure(const GaitSpec& spec, double control_period_s) {
  spec_ = spec;
  step_rad_ = 2.0 * std::numbers::pi * control_period_s / spec.period_s;
  reset();
}

void GaitPhase::reset() {
  phase_ = spec_.offsets;
  standing_ = false;
}

void GaitPhase::step(const CommandVector& command) {
  constexpr double kPi = std::numbers::pi;
  for (double& phase : phase_) phase = std::fmod(phase + step_rad_ + kPi, 2.0 * kPi) - kPi;
  const double lin = std::hypot(command[kVx], command[kVy]);
  const double ang = std::abs(command[kWz]);
  if (lin < spec_.stand_still_lin && ang < spec_.stand_still_ang) {
    phase_ = {kPi, kPi};
    standing_ = true;
  } else if (standing_) {
    phase_ = spec_.offsets;
    standing_ = false;
  }
}

}  // namespace handoff
