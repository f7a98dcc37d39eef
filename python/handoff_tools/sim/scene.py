"""Write the standalone MJCF the C++ sim bridge (handoff-sim-bridge / MujocoSim) loads.

The robot comes from mjlab's G1 Entity spec so armature, collision classes and foot
friction are exactly what the policies were trained with. mjlab's position actuators
are replaced by torque motors because the bridge plays the motor drivers itself
(tau = kp (q* - q) + kd (dq* - dq) + tau_ff, clamped at the effort limit), the way the
real robot's drivers do; one motor per joint in the robot YAML's motor order, so
`ctrl[i]` is motor i.

    python -m handoff_tools.sim.scene --robot config/robots/g1_29dof.yaml \
        --out build/scene/g1_scene.xml
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from handoff_tools.config_fields import load_yaml

# Sensor names the bridge looks up (runtime/sim_bridge/mujoco_sim.cpp).
IMU_QUAT_SENSOR = "handoff_imu_quat"
IMU_GYRO_SENSOR = "handoff_imu_gyro"
IMU_ACCEL_SENSOR = "handoff_imu_accel"
STAND_KEYFRAME = "stand"


def _load_robot(robot_yaml_path: Path) -> dict:
    robot = load_yaml(robot_yaml_path)
    for key in ("joints", "root", "sites"):
        if key not in robot:
            raise ValueError(f"{robot_yaml_path}: missing `{key}`")
    if "imu" not in robot["sites"]:
        raise ValueError(f"{robot_yaml_path}: sites.imu missing")
    return robot


def _g1_spec():
    from mjlab.asset_zoo.robots.unitree_g1 import g1_constants as g1
    from mjlab.entity.entity import Entity

    return Entity(g1.get_g1_robot_cfg()).spec, Path(g1.G1_XML).parent


def build_scene(robot_yaml_path, out_xml_path, timestep: float = 0.002, payload: bool | None = None) -> Path:
    """Build the scene MJCF and write it to `out_xml_path`; returns the path.

    payload: None follows the YAML's `payload.enabled`; True/False overrides it.
    """
    import mujoco

    robot = _load_robot(Path(robot_yaml_path))
    spec, xml_dir = _g1_spec()

    # Absolute mesh path: the written XML must load from any directory.
    spec.meshdir = str((xml_dir / spec.meshdir).resolve())

    spec.option.timestep = float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.iterations = 10
    spec.option.ls_iterations = 20

    # mjlab's keyframe carries ctrl for its position actuators; it is rebuilt below.
    for key in list(spec.keys):
        spec.delete(key)
    for actuator in list(spec.actuators):
        spec.delete(actuator)

    joint_names = [j["name"] for j in robot["joints"]]
    for joint in robot["joints"]:
        if spec.joint(joint["name"]) is None:
            raise ValueError(f"joint {joint['name']} from the robot YAML is not in the MJCF")
        effort = float(joint["effort_limit"])
        spec.add_actuator(
            name=joint["name"],
            target=joint["name"],
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            biastype=mujoco.mjtBias.mjBIAS_NONE,
            gainprm=[1.0] + [0.0] * 9,
            gear=[1.0, 0, 0, 0, 0, 0],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            ctrlrange=[-effort, effort],
        )

    # Visuals without a skybox: a checker floor, one directional light and a headlight.
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.25, 0.3, 0.35], rgb2=[0.15, 0.2, 0.25], width=512, height=512)
    floor_material = spec.add_material(name="floor_grid", texrepeat=[8, 8], reflectance=0.05)
    floor_material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                            material="floor_grid", contype=1, conaffinity=1, condim=3)
    spec.worldbody.add_light(name="sun", pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             diffuse=[0.7, 0.7, 0.7], specular=[0.1, 0.1, 0.1])
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]

    imu_site = robot["sites"]["imu"]
    if spec.site(imu_site) is None:
        raise ValueError(f"IMU site {imu_site} is not in the MJCF")
    spec.add_sensor(name=IMU_QUAT_SENSOR, type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=imu_site)  # world frame (no reftype)
    spec.add_sensor(name=IMU_GYRO_SENSOR, type=mujoco.mjtSensor.mjSENS_GYRO,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=imu_site)
    spec.add_sensor(name=IMU_ACCEL_SENSOR, type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=imu_site)

    payload_cfg = robot.get("payload") or {}
    use_payload = bool(payload_cfg.get("enabled", False)) if payload is None else bool(payload)
    if use_payload:
        for mass in payload_cfg.get("masses", []):
            body = spec.body(mass["body"])
            if body is None:
                raise ValueError(f"payload {mass['name']}: body {mass['body']} is not in the MJCF")
            # Mass only: it must not change the contact set the policies were trained with.
            # A welded child body: the robot's bodies carry explicit <inertial>, so with
            # inertiafromgeom=auto a geom added to them would contribute no mass.
            holder = body.add_body(name=f"payload_{mass['name']}", pos=[float(v) for v in mass["pos"]])
            geom = holder.add_geom(name=f"payload_{mass['name']}", type=mujoco.mjtGeom.mjGEOM_BOX)
            geom.size = [float(v) for v in mass["half_size"]]
            geom.mass = float(mass["mass"])
            geom.contype, geom.conaffinity, geom.group = 0, 0, 1
            geom.rgba = [0.9, 0.5, 0.1, 0.8]

    # The stand keyframe needs qpos addresses, which only the compiled model knows.
    model = spec.compile()
    qpos = model.qpos0.copy()
    root_joint = next(i for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_FREE)
    adr = model.jnt_qposadr[root_joint]
    qpos[adr:adr + 7] = [0.0, 0.0, float(robot["root"]["default_height"]), 1.0, 0.0, 0.0, 0.0]
    for joint in robot["joints"]:
        qpos[model.jnt_qposadr[model.joint(joint["name"]).id]] = float(joint["default_pos"])
    spec.add_key(name=STAND_KEYFRAME, qpos=qpos.tolist(), ctrl=[0.0] * len(joint_names))

    model = spec.compile()
    actuator_order = [model.actuator(i).name for i in range(model.nu)]
    if actuator_order != joint_names:
        raise RuntimeError("actuator order differs from the robot YAML's motor order")

    out = Path(out_xml_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(spec.to_xml())
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Write the sim bridge's MuJoCo scene.")
    parser.add_argument("--robot", required=True, help="robot YAML (config/robots/<robot>.yaml)")
    parser.add_argument("--out", required=True, help="output MJCF path")
    parser.add_argument("--timestep", type=float, default=0.002, help="physics timestep in s")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--payload", dest="payload", action="store_true", default=None,
                       help="add the payload masses (default: the YAML's payload.enabled)")
    group.add_argument("--no-payload", dest="payload", action="store_false")
    args = parser.parse_args(argv)
    out = build_scene(args.robot, args.out, timestep=args.timestep, payload=args.payload)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
