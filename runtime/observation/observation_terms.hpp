// The registry of observation terms: each name maps to a builder that writes `dim`
// raw (unscaled) values for the current tick. Contracts name terms from here; the
// builder looks them up once at configure time, so nothing is searched per tick.
#pragma once

#include <array>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "common/types.hpp"

namespace handoff {

// Everything a term may read. Joint data is in motor order; `policy_to_motor`
// maps policy index -> motor index, and default_pos/last_action are in policy order.
struct ObservationContext {
  const RobotState* state = nullptr;
  const int* policy_to_motor = nullptr;
  const double* default_pos = nullptr;
  const double* last_action = nullptr;  // raw policy output after clip
  int num_actions = 0;
  const CommandVector* command = nullptr;
  std::array<double, 2> gait_phase{};  // [left, right], rad
};

using TermBuilder = void (*)(const ObservationContext& context, std::span<double> out);

struct TermDefinition {
  std::string name;
  TermBuilder build = nullptr;
  // Fixed size, or -1 for "one value per policy joint".
  int fixed_dim = 0;
  bool uses_gait = false;

  int dim(int num_actions) const { return fixed_dim < 0 ? num_actions : fixed_dim; }
};

// The term with this name, or nullptr.
const TermDefinition* find_observation_term(std::string_view name);
std::vector<std::string> observation_term_names();
// Adds (or replaces) a term; for policies with custom inputs. Not thread-safe with
// concurrent configure() calls.
void register_observation_term(TermDefinition definition);

// Gravity [0, 0, -1] expressed in the frame of `quat_wxyz` (the inverse rotation).
// The quaternion is normalised first; sensors deliver slightly non-unit values.
std::array<double, 3> projected_gravity(const std::array<double, 4>& quat_wxyz);
// Angle between the body z axis and world up, rad.
double tilt_angle(const std::array<double, 4>& quat_wxyz);

}  // namespace handoff
