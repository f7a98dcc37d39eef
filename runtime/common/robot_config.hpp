// The robot description loaded from config/robots/<robot>.yaml: the single source of
// truth for joint order, default pose, gains, limits, key bodies/sites and payload.
#pragma once

#include <array>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace handoff {

// Raised for any invalid configuration file; the message names the file and field.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct JointSpec {
  std::string name;
  int motor_index = 0;
  double default_pos = 0.0;
  double kp = 0.0, kd = 0.0;
  double effort_limit = 0.0, velocity_limit = 0.0, armature = 0.0;
  std::array<double, 2> pos_limit{};       // hard, from the MJCF
  std::array<double, 2> soft_pos_limit{};  // action targets are clamped to these
  double action_scale = 0.0;
};

struct PayloadMass {
  std::string name, body;
  double mass = 0.0;
  std::array<double, 3> pos{}, half_size{};
};

struct RobotConfig {
  std::string name;
  std::string mjcf;  // "mjlab:<path inside the mjlab package>" or a file path
  double default_root_height = 0.0;
  std::string root_body;
  std::vector<JointSpec> joints;  // motor order
  std::map<std::string, std::string> bodies;  // role -> MJCF body name
  std::map<std::string, std::string> sites;   // role -> MJCF site name
  bool payload_enabled = true;
  std::vector<PayloadMass> payload;

  int num_joints() const { return static_cast<int>(joints.size()); }
  int joint_index(const std::string& joint_name) const;  // -1 if absent
  std::vector<std::string> joint_names() const;
  std::vector<double> default_pose() const;

  static RobotConfig load(const std::string& yaml_path);  // throws ConfigError
};

// Resolves RobotConfig::mjcf: "mjlab:<path>" inside the installed mjlab package
// (site_packages_dir()), anything else as a file path.
std::string resolve_model_path(const std::string& mjcf_ref);

}  // namespace handoff
