#include "common/robot_model.hpp"

#include <mujoco/mujoco.h>

namespace handoff {

mjModel* load_robot_model(const std::string& mjcf_path, const std::vector<PayloadMass>& payload) {
  char err[512] = {0};
  if (payload.empty()) {
    mjModel* m = mj_loadXML(mjcf_path.c_str(), nullptr, err, sizeof(err));
    if (!m) throw ConfigError("cannot load the robot model " + mjcf_path + ": " + err);
    return m;
  }
  mjSpec* spec = mj_parseXML(mjcf_path.c_str(), nullptr, err, sizeof(err));
  if (!spec) throw ConfigError("cannot parse the robot model " + mjcf_path + ": " + err);
  for (const PayloadMass& p : payload) {
    mjsBody* parent = mjs_findBody(spec, p.body.c_str());
    if (parent == nullptr) {
      mj_deleteSpec(spec);
      throw ConfigError("payload " + p.name + ": body " + p.body + " is not in " + mjcf_path);
    }
    mjsBody* holder = mjs_addBody(parent, nullptr);
    mjs_setName(holder->element, ("payload_" + p.name).c_str());
    for (int k = 0; k < 3; ++k) holder->pos[k] = p.pos[k];
    mjsGeom* geom = mjs_addGeom(holder, nullptr);
    geom->type = mjGEOM_BOX;
    for (int k = 0; k < 3; ++k) geom->size[k] = p.half_size[k];
    geom->mass = p.mass;
    geom->contype = 0;
    geom->conaffinity = 0;
  }
  mjModel* m = mj_compile(spec, nullptr);
  const std::string why = m ? "" : mjs_getError(spec);
  mj_deleteSpec(spec);
  if (!m) throw ConfigError("cannot compile " + mjcf_path + " with its payload: " + why);
  return m;
}

mjModel* load_robot_model(const RobotConfig& robot) {
  return load_robot_model(resolve_model_path(robot.mjcf),
                          robot.payload_enabled ? robot.payload : std::vector<PayloadMass>{});
}

}  // namespace handoff
