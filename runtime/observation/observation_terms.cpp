#include "observation/observation_terms.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <mutex>

namespace handoff {

std::array<double, 3> projected_gravity(const std::array<double, 4>& quat_wxyz) {
  const double norm = std::sqrt(quat_wxyz[0] * quat_wxyz[0] + quat_wxyz[1] * quat_wxyz[1] +
                                quat_wxyz[2] * quat_wxyz[2] + quat_wxyz[3] * quat_wxyz[3]);
  const double w = quat_wxyz[0] / norm, x = quat_wxyz[1] / norm, y = quat_wxyz[2] / norm, z = quat_wxyz[3] / norm;
  // R^T * (0, 0, -1) is minus the third row of R.
  return {-(2.0 * (x * z - w * y)), -(2.0 * (y * z + w * x)), -(1.0 - 2.0 * (x * x + y * y))};
}

double tilt_angle(const std::array<double, 4>& quat_wxyz) {
  const std::array<double, 3> gravity = projected_gravity(quat_wxyz);
  return std::acos(std::clamp(-gravity[2], -1.0, 1.0));
}

namespace {

void term_projected_gravity(const ObservationContext& c, std::span<double> out) {
  const std::array<double, 3> g = projected_gravity(c.state->imu.quat_wxyz);
  std::copy(g.begin(), g.end(), out.begin());
}

void term_base_ang_vel(const ObservationContext& c, std::span<double> out) {
  std::copy(c.state->imu.gyro.begin(), c.state->imu.gyro.end(), out.begin());
}

void term_joint_pos_rel(const ObservationContext& c, std::span<double> out) {
  for (int i = 0; i < c.num_actions; ++i) out[i] = c.state->q[c.policy_to_motor[i]] - c.default_pos[i];
}

void term_joint_vel(const ObservationContext& c, std::span<double> out) {
  for (int i = 0; i < c.num_actions; ++i) out[i] = c.state->dq[c.policy_to_motor[i]];
}

void term_last_action(const ObservationContext& c, std::span<double> out) {
  std::copy(c.last_action, c.last_action + c.num_actions, out.begin());
}

void term_velocity_command(const ObservationContext& c, std::span<double> out) {
  out[0] = (*c.command)[kVx];
  out[1] = (*c.command)[kVy];
  out[2] = (*c.command)[kWz];
}

void term_command_lin_vel(const ObservationContext& c, std::span<double> out) {
  out[0] = (*c.command)[kVx];
  out[1] = (*c.command)[kVy];
}

void term_command_ang_vel(const ObservationContext& c, std::span<double> out) { out[0] = (*c.command)[kWz]; }

void term_handoff_command(const ObservationContext& c, std::span<double> out) {
  std::copy(c.command->begin(), c.command->end(), out.begin());
}

void term_gait_phase_sin(const ObservationContext& c, std::span<double> out) {
  out[0] = std::sin(c.gait_phase[0]);
  out[1] = std::sin(c.gait_phase[1]);
}

void term_gait_phase_cos(const ObservationContext& c, std::span<double> out) {
  out[0] = std::cos(c.gait_phase[0]);
  out[1] = std::cos(c.gait_phase[1]);
}

void term_gait_phase(const ObservationContext& c, std::span<double> out) {
  out[0] = std::sin(c.gait_phase[0]);
  out[1] = std::cos(c.gait_phase[0]);
  out[2] = std::sin(c.gait_phase[1]);
  out[3] = std::cos(c.gait_phase[1]);
}

struct Registry {
  std::mutex mutex;
  std::deque<TermDefinition> terms;  // deque: pointers handed out stay valid when terms are added
};

Registry& registry() {
  static Registry instance{{},
                           {
                               {"projected_gravity", term_projected_gravity, 3, false},
                               {"base_ang_vel", term_base_ang_vel, 3, false},
                               {"joint_pos_rel", term_joint_pos_rel, -1, false},
                               {"joint_vel", term_joint_vel, -1, false},
                               {"last_action", term_last_action, -1, false},
                               {"velocity_command", term_velocity_command, 3, false},
                               {"command_lin_vel", term_command_lin_vel, 2, false},
                               {"command_ang_vel", term_command_ang_vel, 1, false},
                               {"handoff_command", term_handoff_command, kCommandDim, false},
                               {"gait_phase_sin", term_gait_phase_sin, 2, true},
                               {"gait_phase_cos", term_gait_phase_cos, 2, true},
                               {"gait_phase", term_gait_phase, 4, true},
                           }};
  return instance;
}

}  // namespace

const TermDefinition* find_observation_term(std::string_view name) {
  Registry& reg = registry();
  std::lock_guard<std::mutex> lock(reg.mutex);
  for (const TermDefinition& term : reg.terms) {
    if (term.name == name) return &term;
  }
  return nullptr;
}

std::vector<std::string> observation_term_names() {
  Registry& reg = registry();
  std::lock_guard<std::mutex> lock(reg.mutex);
  std::vector<std::string> names;
  for (const TermDefinition& term : reg.terms) names.push_back(term.name);
  return names;
}

void register_observation_term(TermDefinition definition) {
  Registry& reg = registry();
  std::lock_guard<std::mutex> lock(reg.mutex);
  for (TermDefinition& term : reg.terms) {
    if (term.name == definition.name) {
      term = std::move(definition);
      return;
    }
  }
  reg.terms.push_back(std::move(definition));
}

}  // namespace handoff
