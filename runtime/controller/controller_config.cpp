#include <cstdlib>

#include "common/yaml_fields.hpp"
#include "controller/controller.hpp"
#include "safety/remote_map.hpp"

namespace handoff {

using namespace yaml_fields;

namespace {

void read_optional(const YAML::Node& node, const char* key, const std::string& path, const std::string& file,
                   double* value) {
  if (node[key].IsDefined()) *value = as_double(node[key], join(path, key), file);
}

}  // namespace

ControllerConfig ControllerConfig::parse(const YAML::Node& node, const std::string& file) {
  if (!node.IsMap()) fail(file, "controller", "expected a mapping");
  const std::string path = "controller";
  reject_unknown(node,
                      {"tracker_rate_hz", "command_timeout_s", "command_decay_s", "stand_up_duration_s",
                       "auto_policy_after_stand_up", "damping_kd_scale", "safety", "cop_filter", "remote", "link",
                       "planner", "operator"},
                      path, file);

  ControllerConfig config;
  read_optional(node, "tracker_rate_hz", path, file, &config.tracker_rate_hz);
  read_optional(node, "command_timeout_s", path, file, &config.command_timeout_s);
  read_optional(node, "command_decay_s", path, file, &config.command_decay_s);
  read_optional(node, "stand_up_duration_s", path, file, &config.stand_up_duration_s);
  read_optional(node, "damping_kd_scale", path, file, &config.damping_kd_scale);
  if (node["auto_policy_after_stand_up"].IsDefined()) {
    config.auto_policy_after_stand_up =
        as_bool(node["auto_policy_after_stand_up"], join(path, "auto_policy_after_stand_up"), file);
  }
  if (node["safety"].IsDefined()) {
    YAML::Node safety = node["safety"];
    const std::string safety_path = join(path, "safety");
    if (!safety.IsMap()) fail(file, safety_path, "expected a mapping");
    reject_unknown(safety,
                        {"max_tilt_rad", "joint_velocity_factor", "state_timeout_s", "max_angular_velocity_rad_s",
                         "lost_connection_s", "motor_temperature_limit_c", "motor_temperature_hysteresis_c",
                         "motor_fault_mask", "battery_min_voltage_v", "command_stale_s", "loop_overruns_in_a_row",
                         "reactions"},
                        safety_path, file);
    SafetyThresholds& t = config.safety;
    read_optional(safety, "max_tilt_rad", safety_path, file, &t.max_tilt_rad);
    read_optional(safety, "joint_velocity_factor", safety_path, file, &t.joint_velocity_factor);
    read_optional(safety, "state_timeout_s", safety_path, file, &t.state_timeout_s);
    read_optional(safety, "max_angular_velocity_rad_s", safety_path, file, &t.max_angular_velocity_rad_s);
    read_optional(safety, "lost_connection_s", safety_path, file, &t.lost_connection_s);
    read_optional(safety, "motor_temperature_limit_c", safety_path, file, &t.motor_temperature_limit_c);
    read_optional(safety, "motor_temperature_hysteresis_c", safety_path, file, &t.motor_temperature_hysteresis_c);
    read_optional(safety, "battery_min_voltage_v", safety_path, file, &t.battery_min_voltage_v);
    read_optional(safety, "command_stale_s", safety_path, file, &t.command_stale_s);
    if (safety["loop_overruns_in_a_row"].IsDefined()) {
      t.loop_overruns_in_a_row =
          as_int(safety["loop_overruns_in_a_row"], join(safety_path, "loop_overruns_in_a_row"), file);
    }
    if (safety["motor_fault_mask"].IsDefined()) {
      const std::string mask_path = join(safety_path, "motor_fault_mask");
      const std::string text = as_string(safety["motor_fault_mask"], mask_path, file);
      char* end = nullptr;
      const unsigned long long mask = std::strtoull(text.c_str(), &end, 0);
      if (text.empty() || *end != '\0' || mask > 0xFFFFFFFFull) {
        fail(file, mask_path, "must be a 32-bit mask (e.g. 0xFFFFFFFF), got '" + text + "'");
      }
      t.motor_fault_mask = static_cast<uint32_t>(mask);
    }
    if (safety["reactions"].IsDefined()) {
      YAML::Node reactions = safety["reactions"];
      const std::string reactions_path = join(safety_path, "reactions");
      if (!reactions.IsMap()) fail(file, reactions_path, "expected a mapping of fault -> off|hold|damp|passive");
      for (const auto& item : reactions) {
        const std::string key = item.first.Scalar();
        const std::string key_path = join(reactions_path, key);
        FaultId id;
        if (!parse_fault_id(key.c_str(), &id) || id == FaultId::kCount) {
          std::string known;
          for (int i = 0; i < kFaultCount; ++i) known += std::string(i ? ", " : "") + to_string(static_cast<FaultId>(i));
          fail(file, key_path, "unknown fault (known: " + known + ")");
        }
        const std::string value = as_string(item.second, key_path, file);
        FaultReaction reaction;
        if (!parse_fault_reaction(value.c_str(), &reaction)) {
          fail(file, key_path, "must be off, hold, hold_policy, damp or passive, got '" + value + "'");
        }
        if (id == FaultId::kNonFinite && reaction != FaultReaction::kDamp) {
          fail(file, key_path, "a non-finite state always damps (only 'damp' is accepted)");
        }
        if (reaction == FaultReaction::kHoldPolicy && id != FaultId::kCommandStale) {
          fail(file, key_path, "'hold_policy' is for command_stale only (the policy is what holds)");
        }
        if (reaction == FaultReaction::kHold &&
            (id == FaultId::kStaleState || id == FaultId::kLostConnection || id == FaultId::kOrientation ||
             id == FaultId::kCrcFailures)) {
          fail(file, key_path, std::string("'hold' cannot act on ") + to_string(id) +
                                   " (standing up needs a fresh, upright state): use damp or passive");
        }
        t.reactions[static_cast<int>(id)] = reaction;
      }
    }
  }

  if (node["link"].IsDefined()) {
    YAML::Node link = node["link"];
    const std::string link_path = join(path, "link");
    if (!link.IsMap()) fail(file, link_path, "expected a mapping");
    reject_unknown(link, {"max_repeated_states", "max_state_lag_s"}, link_path, file);
    if (link["max_repeated_states"].IsDefined()) {
      config.link.max_repeated_states =
          as_int(link["max_repeated_states"], join(link_path, "max_repeated_states"), file);
    }
    read_optional(link, "max_state_lag_s", link_path, file, &config.link.max_state_lag_s);
  }

  if (node["planner"].IsDefined()) {
    YAML::Node planner = node["planner"];
    const std::string planner_path = join(path, "planner");
    if (!planner.IsMap()) fail(file, planner_path, "expected a mapping");
    reject_unknown(planner, {"max_rate_hz", "burst"}, planner_path, file);
    read_optional(planner, "max_rate_hz", planner_path, file, &config.planner.max_rate_hz);
    if (planner["burst"].IsDefined()) config.planner.burst = as_int(planner["burst"], join(planner_path, "burst"), file);
  }

  if (node["operator"].IsDefined()) {
    YAML::Node op = node["operator"];
    const std::string op_path = join(path, "operator");
    if (!op.IsMap()) fail(file, op_path, "expected a mapping");
    reject_unknown(op, {"max_request_age_s", "estop_reset"}, op_path, file);
    read_optional(op, "max_request_age_s", op_path, file, &config.operator_gate.max_request_age_s);
    if (op["estop_reset"].IsDefined()) {
      YAML::Node reset = op["estop_reset"];
      const std::string reset_path = join(op_path, "estop_reset");
      if (!reset.IsMap()) fail(file, reset_path, "expected a mapping of lcm|remote -> [allowed sources]");
      for (const auto& item : reset) {
        const std::string key = item.first.Scalar();
        OperatorSource latched;
        if (!parse_operator_source(key, &latched)) fail(file, join(reset_path, key), "unknown source (known: lcm, remote)");
        uint8_t mask = 0;
        const std::vector<std::string> sources = as_strings(item.second, join(reset_path, key), file);
        for (size_t i = 0; i < sources.size(); ++i) {
          OperatorSource allowed;
          if (!parse_operator_source(sources[i], &allowed)) {
            fail(file, index(join(reset_path, key), i), "unknown source '" + sources[i] + "' (known: lcm, remote)");
          }
          mask |= static_cast<uint8_t>(1u << static_cast<int>(allowed));
        }
        if (mask == 0) fail(file, join(reset_path, key), "an e-stop nobody may reset needs a restart: list a source");
        config.operator_gate.estop_reset[static_cast<int>(latched)] = mask;
      }
    }
  }

  if (node["remote"].IsDefined()) {
    YAML::Node remote = node["remote"];
    const std::string remote_path = join(path, "remote");
    if (!remote.IsMap()) fail(file, remote_path, "expected a mapping");
    reject_unknown(remote, {"enabled", "stand", "policy", "damp", "reset"}, remote_path, file);
    if (remote["enabled"].IsDefined()) {
      config.remote.enabled = as_bool(remote["enabled"], join(remote_path, "enabled"), file);
    }
    for (int a = 0; a < kRemoteActionCount; ++a) {
      const char* key = to_string(static_cast<RemoteAction>(a));
      if (!remote[key].IsDefined()) continue;
      const std::string action_path = join(remote_path, key);
      uint16_t mask = 0;
      const std::vector<std::string> buttons = as_strings(remote[key], action_path, file);
      for (size_t i = 0; i < buttons.size(); ++i) {
        const int bit = remote_button_bit(buttons[i]);
        if (bit < 0) {
          std::string known;
          for (int b = 0; b < kRemoteButtonCount; ++b) known += std::string(b ? " " : "") + kRemoteButtonNamesInBitOrder[b];
          fail(file, index(action_path, i), "unknown button '" + buttons[i] + "' (buttons: " + known + ")");
        }
        if (mask & (1u << bit)) fail(file, index(action_path, i), "button '" + buttons[i] + "' listed twice");
        mask |= static_cast<uint16_t>(1u << bit);
      }
      if (buttons.size() > 2) fail(file, action_path, "at most two buttons (a chord)");
      config.remote.masks[a] = mask;
    }
    const std::string problem = validate(config.remote);
    if (!problem.empty()) fail(file, remote_path, problem);
  }

  if (node["cop_filter"].IsDefined()) {
    YAML::Node cop = node["cop_filter"];
    const std::string cop_path = join(path, "cop_filter");
    if (!cop.IsMap()) fail(file, cop_path, "expected a mapping");
    reject_unknown(cop,
                        {"enabled", "delta", "h_tgt", "max_correction", "max_foot_tilt", "max_foot_dz", "max_gyro",
                         "max_com_speed", "max_com_height"},
                        cop_path, file);
    CopFilterConfig& c = config.cop_filter;
    if (cop["enabled"].IsDefined()) c.enabled = as_bool(cop["enabled"], join(cop_path, "enabled"), file);
    read_optional(cop, "delta", cop_path, file, &c.delta);
    read_optional(cop, "h_tgt", cop_path, file, &c.h_tgt);
    read_optional(cop, "max_correction", cop_path, file, &c.max_correction);
    read_optional(cop, "max_foot_tilt", cop_path, file, &c.max_foot_tilt);
    read_optional(cop, "max_foot_dz", cop_path, file, &c.max_foot_dz);
    read_optional(cop, "max_gyro", cop_path, file, &c.max_gyro);
    read_optional(cop, "max_com_speed", cop_path, file, &c.max_com_speed);
    read_optional(cop, "max_com_height", cop_path, file, &c.max_com_height);
    if (c.delta < 0.0) fail(file, join(cop_path, "delta"), "must be >= 0");
    if (c.max_correction < 0.0) fail(file, join(cop_path, "max_correction"), "must be >= 0");
  }

  // Every rate, timeout and threshold has a range: a typo (1e9 Hz, a 100 rad tilt, a
  // zero damping gain) must stop the start, not silently spin, never fault or go limp.
  constexpr double kPi = 3.14159265358979323846;
  struct Range { const char* field; double value; double lo, hi; bool lo_open; };
  const SafetyThresholds& t = config.safety;
  const Range ranges[] = {
      {"controller.tracker_rate_hz", config.tracker_rate_hz, 50.0, 2000.0, false},
      {"controller.command_timeout_s", config.command_timeout_s, 0.0, 1.0, false},
      {"controller.command_decay_s", config.command_decay_s, 0.0, 5.0, false},
      {"controller.stand_up_duration_s", config.stand_up_duration_s, 0.0, 60.0, true},
      {"controller.damping_kd_scale", config.damping_kd_scale, 0.0, 10.0, true},
      {"controller.safety.max_tilt_rad", t.max_tilt_rad, 0.0, kPi / 2, true},
      {"controller.safety.joint_velocity_factor", t.joint_velocity_factor, 0.0, 10.0, true},
      {"controller.safety.state_timeout_s", t.state_timeout_s, 0.0, 1.0, true},
      {"controller.safety.max_angular_velocity_rad_s", t.max_angular_velocity_rad_s, 0.0, 100.0, true},
      {"controller.safety.lost_connection_s", t.lost_connection_s, 0.0, 1.0, true},
      {"controller.safety.motor_temperature_hysteresis_c", t.motor_temperature_hysteresis_c, 0.0, 50.0, false},
      {"controller.safety.motor_temperature_limit_c", t.motor_temperature_limit_c, 0.0, 200.0, true},
      {"controller.safety.battery_min_voltage_v", t.battery_min_voltage_v, 0.0, 100.0, false},
      {"controller.safety.command_stale_s", t.command_stale_s, 0.0, 60.0, true},
      {"controller.safety.loop_overruns_in_a_row", static_cast<double>(t.loop_overruns_in_a_row), 1.0, 100000.0, false},
      {"controller.link.max_repeated_states", static_cast<double>(config.link.max_repeated_states), 1.0, 1000.0, false},
      {"controller.link.max_state_lag_s", config.link.max_state_lag_s, 0.0, 1.0, true},
      {"controller.planner.max_rate_hz", config.planner.max_rate_hz, 1.0, 2000.0, false},
      {"controller.planner.burst", static_cast<double>(config.planner.burst), 1.0, 1000.0, false},
      {"controller.operator.max_request_age_s", config.operator_gate.max_request_age_s, 0.0, 10.0, true},
      {"controller.cop_filter.delta", config.cop_filter.delta, 0.0, 0.5, false},
      {"controller.cop_filter.max_correction", config.cop_filter.max_correction, 0.0, 1.0, false},
  };
  for (const Range& r : ranges) check_range(r.value, r.lo, r.hi, r.lo_open, r.field, file);
  if (!(t.motor_temperature_limit_c > t.motor_temperature_hysteresis_c)) {
    fail(file, "controller.safety.motor_temperature_limit_c", "must be > motor_temperature_hysteresis_c");
  }
  if (!(t.command_stale_s > config.command_timeout_s)) {
    fail(file, "controller.safety.command_stale_s",
         "must be > controller.command_timeout_s (the command decays to hold before the planner counts as gone)");
  }
  return config;
}

}  // namespace handoff
