// The robot's MuJoCo model as the runtime's kinematic stages use it (CoP filter, arm IK,
// gravity feed-forward, stance): the MJCF with the robot config's payload masses welded on,
// so every stage sees the masses the sim scene (and the robot) carries.
#pragma once

#include <string>
#include <vector>

#include "common/robot_config.hpp"

struct mjModel_;

namespace handoff {

// A child body per payload mass holding a box geom of that mass (the robot's bodies carry
// explicit inertials, so a geom added to them directly would add no mass), no contacts.
// Throws ConfigError naming the file. The caller owns the model (mj_deleteModel).
mjModel_* load_robot_model(const std::string& mjcf_path, const std::vector<PayloadMass>& payload);
// The robot config's MJCF (resolved) with its payload when enabled.
mjModel_* load_robot_model(const RobotConfig& robot);

}  // namespace handoff
