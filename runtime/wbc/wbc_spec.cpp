#include "wbc/wbc_spec.hpp"

#include <cmath>
#include <set>

#include "common/yaml_fields.hpp"

namespace handoff {

using namespace yaml_fields;

const char* to_string(MaskValue value) {
  switch (value) {
    case MaskValue::kKeep: return "keep";
    case MaskValue::kDefault: return "default";
    case MaskValue::kZero: return "zero";
  }
  return "?";
}

namespace {

MaskValue mask_value(const YAML::Node& parent, const std::string& key, MaskValue fallback, bool allow_default,
                     const std::string& file) {
  const YAML::Node node = parent[key];
  if (!node.IsDefined() || node.IsNull()) return fallback;
  const std::string path = join("observation_mask", key);
  const std::string text = as_string(node, path, file);
  if (text == "keep") return MaskValue::kKeep;
  if (text == "zero") return MaskValue::kZero;
  if (text == "default" && allow_default) return MaskValue::kDefault;
  fail(file, path, std::string("expected ") + (allow_default ? "keep, default or zero" : "keep or zero") + ", got '" +
                       text + "'");
}

// Joint names that must be joints of the robot, each once.
std::vector<std::string> robot_joints(const YAML::Node& node, const std::string& path, const RobotConfig& robot,
                                      const std::string& file) {
  std::vector<std::string> names = as_strings(node, path, file);
  std::set<std::string> seen;
  for (size_t i = 0; i < names.size(); ++i) {
    if (robot.joint_index(names[i]) < 0) fail(file, index(path, i), "'" + names[i] + "' is not a joint of the robot");
    if (!seen.insert(names[i]).second) fail(file, index(path, i), "'" + names[i] + "' is listed twice");
  }
  return names;
}

double optional_double(const YAML::Node& parent, const std::string& key, double fallback, const std::string& path,
                       const std::string& file) {
  const YAML::Node node = parent[key];
  return node.IsDefined() && !node.IsNull() ? as_double(node, join(path, key), file) : fallback;
}

void check_known(const YAML::Node& node, const std::set<std::string>& known, const std::string& path,
                 const std::string& file) {
  for (const auto& item : node) {
    const std::string key = item.first.as<std::string>();
    if (!known.count(key)) {
      std::string list;
      for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
      fail(file, join(path, key), "unknown field (known: " + list + ")");
    }
  }
}

void positive(double value, const std::string& path, const std::string& file) {
  if (!(value > 0.0)) fail(file, path, "must be > 0");
}

StanceSpec parse_stance(const YAML::Node& node, const PolicyContract& contract, const std::string& file) {
  check_known(node, {"enabled", "nominal_height", "min_height", "max_height", "velocity_gate", "height_gate",
                     "blend_s", "return_tolerance", "height_rate", "kp_scale_legs", "kd_scale_legs", "kp_scale_waist",
                     "kd_scale_waist", "com_damping", "com_offset_x", "ankle_pitch_min"},
              "stance", file);
  StanceSpec s;
  s.enabled = get_bool(node, "enabled", "stance", file);
  s.nominal_height = optional_double(node, "nominal_height", s.nominal_height, "stance", file);
  s.min_height = optional_double(node, "min_height", s.min_height, "stance", file);
  s.max_height = optional_double(node, "max_height", s.max_height, "stance", file);
  s.velocity_gate = optional_double(node, "velocity_gate", s.velocity_gate, "stance", file);
  s.height_gate = optional_double(node, "height_gate", s.height_gate, "stance", file);
  s.blend_s = optional_double(node, "blend_s", s.blend_s, "stance", file);
  s.return_tolerance = optional_double(node, "return_tolerance", s.return_tolerance, "stance", file);
  s.height_rate = optional_double(node, "height_rate", s.height_rate, "stance", file);
  if (!(s.min_height > 0.0 && s.min_height < s.nominal_height && s.nominal_height <= s.max_height)) {
    fail(file, "stance", "expected 0 < min_height < nominal_height <= max_height");
  }
  const std::array<double, 2>& z = contract.command.ranges[kHeight];
  if (s.nominal_height < z[0] || s.nominal_height > z[1]) fail(file, "stance.nominal_height", "outside command.ranges.z");
  if (std::abs(contract.command.hold[kHeight] - s.nominal_height) > 1e-9) {
    fail(file, "stance.nominal_height", "must equal command.hold's z (a stale command returns to the walker)");
  }
  positive(s.velocity_gate, "stance.velocity_gate", file);
  positive(s.height_gate, "stance.height_gate", file);
  if (s.blend_s < 0.0 || s.blend_s > 5.0) fail(file, "stance.blend_s", "must be in [0, 5] s");
  if (!(s.return_tolerance >= s.height_gate)) {
    fail(file, "stance.return_tolerance", "must be >= stance.height_gate (else the walker could never return)");
  }
  if (!(s.height_rate > 0.0 && s.height_rate <= 1.0)) fail(file, "stance.height_rate", "must be in (0, 1] m/s");
  StanceConfig& c = s.solver;
  c.min_height = s.min_height;
  c.max_height = s.max_height;
  c.nominal_height = s.nominal_height;
  c.height_rate = s.height_rate;
  c.policy_dt = contract.control_period_s;
  const struct { const char* key; double* value; double lo, hi; } gains[] = {
      {"kp_scale_legs", &c.kp_scale_legs, 0.5, 6.0},   {"kd_scale_legs", &c.kd_scale_legs, 0.5, 4.0},
      {"kp_scale_waist", &c.kp_scale_waist, 0.5, 6.0}, {"kd_scale_waist", &c.kd_scale_waist, 0.5, 4.0},
      {"com_damping", &c.com_damping, 0.0, 1000.0},    {"com_offset_x", &c.com_offset_x, -0.05, 0.05},
      {"ankle_pitch_min", &c.ankle_pitch_min, -0.85, -0.3}};
  for (const auto& g : gains) {
    *g.value = optional_double(node, g.key, *g.value, "stance", file);
    if (!(*g.value >= g.lo && *g.value <= g.hi)) {
      fail(file, join("stance", g.key), "must be in [" + std::to_string(g.lo) + ", " + std::to_string(g.hi) + "]");
    }
  }
  return s;
}

}  // namespace

WbcSpec WbcSpec::parse(const PolicyContract& contract, const RobotConfig& robot) {
  const std::string& file = contract.source_path;
  if (!contract.is_composite()) throw ContractError(file + ": not a composite contract");
  YAML::Node root;
  try {
    root = YAML::Load(contract.composite_yaml);
  } catch (const YAML::Exception& e) {
    throw ContractError(file + ": YAML error: " + e.what());
  }
  try {
    check_known(root, {"contract_version", "kind", "name", "robot", "base", "command", "observation_mask", "arms",
                       "stance"},
                "", file);
    WbcSpec spec;

    if (const YAML::Node mask = root["observation_mask"]; mask.IsDefined() && !mask.IsNull()) {
      check_known(mask, {"joints", "joint_pos", "joint_vel", "last_action"}, "observation_mask", file);
      spec.mask.joints = robot_joints(require(mask, "joints", "observation_mask", file), "observation_mask.joints",
                                      robot, file);
      spec.mask.joint_pos = mask_value(mask, "joint_pos", MaskValue::kDefault, true, file);
      spec.mask.joint_vel = mask_value(mask, "joint_vel", MaskValue::kZero, false, file);
      spec.mask.last_action = mask_value(mask, "last_action", MaskValue::kKeep, false, file);
    }

    const YAML::Node arms = require(root, "arms", "", file);
    check_known(arms, {"joints", "ready", "root_body", "wrist_bodies", "ik", "gravity_feedforward", "frozen_joints",
                       "kp_scale", "kd_scale"},
                "arms", file);
    spec.arms.kp_scale = optional_double(arms, "kp_scale", 1.0, "arms", file);
    spec.arms.kd_scale = optional_double(arms, "kd_scale", 1.0, "arms", file);
    if (!(spec.arms.kp_scale > 0.0 && spec.arms.kp_scale <= 4.0)) fail(file, "arms.kp_scale", "must be in (0, 4]");
    if (!(spec.arms.kd_scale > 0.0 && spec.arms.kd_scale <= 4.0)) fail(file, "arms.kd_scale", "must be in (0, 4]");
    if (arms["frozen_joints"].IsDefined()) {
      const std::string frozen = get_string(arms, "frozen_joints", "arms", file);
      if (frozen == "nominal") {
        spec.arms.frozen = ArmIkSpec::Frozen::kNominal;
      } else if (frozen == "measured") {
        spec.arms.frozen = ArmIkSpec::Frozen::kMeasured;
      } else {
        fail(file, "arms.frozen_joints", "expected nominal or measured, got '" + frozen + "'");
      }
    }
    if (arms["gravity_feedforward"].IsDefined()) {
      spec.arms.gravity_feedforward = get_bool(arms, "gravity_feedforward", "arms", file);
    }
    spec.arms.joints = robot_joints(require(arms, "joints", "arms", file), "arms.joints", robot, file);
    if (spec.arms.joints.empty()) fail(file, "arms.joints", "must not be empty");
    spec.arms.ready = as_doubles(require(arms, "ready", "arms", file), "arms.ready", file);
    if (spec.arms.ready.size() != spec.arms.joints.size()) {
      fail(file, "arms.ready", "expected one value per arm joint (" + std::to_string(spec.arms.joints.size()) + ")");
    }
    for (size_t i = 0; i < spec.arms.ready.size(); ++i) {
      const JointSpec& joint = robot.joints[robot.joint_index(spec.arms.joints[i])];
      if (spec.arms.ready[i] < joint.pos_limit[0] || spec.arms.ready[i] > joint.pos_limit[1]) {
        fail(file, index("arms.ready", i), "outside the joint's limits");
      }
    }
    if (arms["root_body"].IsDefined()) spec.arms.root_body = get_string(arms, "root_body", "arms", file);
    if (arms["wrist_bodies"].IsDefined()) {
      const std::vector<std::string> bodies = as_strings(arms["wrist_bodies"], "arms.wrist_bodies", file);
      if (bodies.size() != 2) fail(file, "arms.wrist_bodies", "expected [left, right]");
      spec.arms.wrist_bodies = {bodies[0], bodies[1]};
    }
    if (const YAML::Node ik = arms["ik"]; ik.IsDefined() && !ik.IsNull()) {
      check_known(ik, {"wrist_cost", "posture_cost", "lm_damping", "solver_damping", "max_iters", "max_step_rad",
                       "lowpass_tau_s", "pos_tol", "stall_tol", "step_tol", "limit_gain"},
                  "arms.ik", file);
      DiffIkConfig& c = spec.arms.ik;
      c.wrist_cost = optional_double(ik, "wrist_cost", c.wrist_cost, "arms.ik", file);
      c.posture_cost = optional_double(ik, "posture_cost", c.posture_cost, "arms.ik", file);
      c.lm_damping = optional_double(ik, "lm_damping", c.lm_damping, "arms.ik", file);
      c.solver_damping = optional_double(ik, "solver_damping", c.solver_damping, "arms.ik", file);
      c.max_step_rad = optional_double(ik, "max_step_rad", c.max_step_rad, "arms.ik", file);
      c.lowpass_tau_s = optional_double(ik, "lowpass_tau_s", c.lowpass_tau_s, "arms.ik", file);
      c.pos_tol = optional_double(ik, "pos_tol", c.pos_tol, "arms.ik", file);
      c.stall_tol = optional_double(ik, "stall_tol", c.stall_tol, "arms.ik", file);
      c.step_tol = optional_double(ik, "step_tol", c.step_tol, "arms.ik", file);
      c.limit_gain = optional_double(ik, "limit_gain", c.limit_gain, "arms.ik", file);
      if (ik["max_iters"].IsDefined()) c.max_iters = get_int(ik, "max_iters", "arms.ik", file);
      positive(c.wrist_cost, "arms.ik.wrist_cost", file);
      if (c.posture_cost < 0.0) fail(file, "arms.ik.posture_cost", "must be >= 0");
      if (c.lm_damping < 0.0) fail(file, "arms.ik.lm_damping", "must be >= 0");
      positive(c.solver_damping, "arms.ik.solver_damping", file);  // keeps H positive definite
      if (c.max_iters < 1 || c.max_iters > 200) fail(file, "arms.ik.max_iters", "must be in [1, 200]");
      if (c.max_step_rad < 0.0) fail(file, "arms.ik.max_step_rad", "must be >= 0 (0 = off)");
      if (c.lowpass_tau_s < 0.0) fail(file, "arms.ik.lowpass_tau_s", "must be >= 0 (0 = off)");
      if (c.limit_gain <= 0.0 || c.limit_gain > 1.0) fail(file, "arms.ik.limit_gain", "must be in (0, 1]");
    }
    spec.arms.ik.rate_hz = 1.0 / contract.control_period_s;  // the IK runs once per policy step

    if (const YAML::Node stance = root["stance"]; stance.IsDefined() && !stance.IsNull()) {
      spec.stance = parse_stance(stance, contract, file);
    }
    return spec;
  } catch (const ContractError&) {
    throw;
  } catch (const ConfigError& e) {
    throw ContractError(e.what());
  }
}

}  // namespace handoff
