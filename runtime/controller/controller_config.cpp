#include <set>

#include "common/yaml_fields.hpp"
#include "controller/controller.hpp"

namespace handoff {

using namespace yaml_fields;

namespace {

// Unknown keys are errors: a misspelt safety threshold must not silently keep its default.
void reject_unknown_keys(const YAML::Node& node, const std::set<std::string>& known, const std::string& path,
                         const std::string& file) {
  for (const auto& item : node) {
    const std::string key = item.first.Scalar();
    if (!known.count(key)) fail(file, join(path, key), "unknown field");
  }
}

void read_optional(const YAML::Node& node, const char* key, const std::string& path, const std::string& file,
                   double* value) {
  if (node[key].IsDefined()) *value = as_double(node[key], join(path, key), file);
}

}  // namespace

ControllerConfig ControllerConfig::load(const std::string& yaml_path) {
  const std::string& file = yaml_path;
  YAML::Node root = load_file(file);
  YAML::Node node = require(root, "controller", "", file);
  if (!node.IsMap()) fail(file, "controller", "expected a mapping");
  const std::string path = "controller";
  reject_unknown_keys(node,
                      {"tracker_rate_hz", "command_timeout_s", "command_decay_s", "stand_up_duration_s",
                       "auto_policy_after_stand_up", "damping_kd_scale", "safety", "cop_filter"},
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
    reject_unknown_keys(safety, {"max_tilt_rad", "joint_velocity_factor", "state_timeout_s"}, safety_path, file);
    read_optional(safety, "max_tilt_rad", safety_path, file, &config.safety.max_tilt_rad);
    read_optional(safety, "joint_velocity_factor", safety_path, file, &config.safety.joint_velocity_factor);
    read_optional(safety, "state_timeout_s", safety_path, file, &config.safety.state_timeout_s);
  }

  if (node["cop_filter"].IsDefined()) {
    YAML::Node cop = node["cop_filter"];
    const std::string cop_path = join(path, "cop_filter");
    if (!cop.IsMap()) fail(file, cop_path, "expected a mapping");
    reject_unknown_keys(cop,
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

  if (config.tracker_rate_hz <= 0.0) fail(file, "controller.tracker_rate_hz", "must be > 0");
  if (config.command_timeout_s < 0.0) fail(file, "controller.command_timeout_s", "must be >= 0");
  if (config.command_decay_s < 0.0) fail(file, "controller.command_decay_s", "must be >= 0");
  if (config.stand_up_duration_s < 0.0) fail(file, "controller.stand_up_duration_s", "must be >= 0");
  if (config.damping_kd_scale < 0.0) fail(file, "controller.damping_kd_scale", "must be >= 0");
  if (config.safety.max_tilt_rad <= 0.0) fail(file, "controller.safety.max_tilt_rad", "must be > 0");
  if (config.safety.joint_velocity_factor <= 0.0) fail(file, "controller.safety.joint_velocity_factor", "must be > 0");
  if (config.safety.state_timeout_s <= 0.0) fail(file, "controller.safety.state_timeout_s", "must be > 0");
  return config;
}

}  // namespace handoff
