"""A task world over the real robot link: this process is the planner, `handoff-runtime` and
`handoff-sim-bridge` are separate processes on LCM, exactly as `handoff sim` runs them.

The planner reads what a planner on the robot would read: `robot_state_t` (joint angles,
IMU, and in sim the ground-truth pelvis position that stands in for the robot's odometry)
and, sim only, `sim_objects_t` (what each gripper holds and the objects' poses, so the
head camera renders the same world). It sends `command_t` (the 10-D command) and
`gripper_t`, and operator `push` requests for the tasks that push.

Lockstep, so a trial replays bit for bit: the runtime waits for a planner command on every
robot state (`--lockstep-command`) and the bridge for every joint command. The session
(sim/run.py) steps the stand-up protocol; from the policy's start on, `advance()` answers
states with the planner's current command until the next 50 Hz boundary and stops in
front of that state, which `observe()` then reports; the command `send()` sets there
answers it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from handoff_tools.planner.runner import Observation, Output
from handoff_tools.run_protocol import COMMAND_PERIOD_S, pre_policy_command
from handoff_tools.sim.run import SimError, SimOptions, SimSession, prepare
from handoff_tools.tasks.catalog import ObjectState
from handoff_tools.geometry import yaw_from_quat

GRIPPER_TOPIC = "HANDOFF_GRIPPER"          # the bridge's --gripper-topic default
OBJECTS_TOPIC = "HANDOFF_SIM_OBJECTS"      # the bridge's --objects-topic default
# The runtime's stand-up, the band and the first policy ticks come first; a trial's time
# limit is counted from the policy's start.
START_DURATION_S = 1e6


class PlannerCommand:
    """The session's command source: what the planner last sent, held between its steps."""

    def __init__(self, hold):
        self.command = tuple(float(v) for v in hold)
        self.quit = False

    def command_at(self, t: float) -> tuple[float, ...]:
        return self.command

    @property
    def quit_requested(self) -> bool:
        return self.quit


class LcmWorld:
    """The `World` of tasks/trial.py on handoff-runtime + handoff-sim-bridge over LCM."""

    def __init__(self, scene_xml: Path, policy: str, log_path: Path, report_path: Path | None = None):
        import mujoco

        self._mj = mujoco
        options = SimOptions(policy=policy, duration_s=START_DURATION_S, command_text=None, lockstep=True,
                             log_path=str(log_path), report_path=str(report_path) if report_path else None,
                             netns="inside", scene_xml=str(scene_xml), progress=False)
        prepared = prepare(options)
        self.hold = tuple(prepared.contract.command.hold)
        self.source = PlannerCommand(pre_policy_command(self.hold))
        self.session = SimSession(prepared)
        self.model = mujoco.MjModel.from_xml_path(str(scene_xml))
        self.data = mujoco.MjData(self.model)
        robot = prepared.robot
        self.joint_names = list(robot.joint_names)
        self._bind_model(robot)
        self._objects: dict[int, object] = {}     # tick -> sim_objects_t
        self._objects_before = None               # the objects message one planner step ago
        self._gripper_seq = 0
        self.session.start(self.source)
        self.session.lc.subscribe(OBJECTS_TOPIC, self._on_objects)
        self._wait_for_policy()

    # ------------------------------------------------------------------ set-up
    def _bind_model(self, robot) -> None:
        mj, model = self._mj, self.model
        pelvis = model.body(robot.root_body).id
        imu = model.site(robot.sites.get("imu", "imu_in_pelvis")).id
        if model.site_bodyid[imu] != pelvis:
            raise SimError(f"the scene's IMU site is not on the root body '{robot.root_body}'")
        self._imu_in_pelvis = model.site_quat[imu].copy()
        free = next(j for j in range(model.njnt)
                    if model.jnt_type[j] == mj.mjtJoint.mjJNT_FREE and model.jnt_bodyid[j] == pelvis)
        self._root_adr = int(model.jnt_qposadr[free])
        self._hinge_adr = np.array([model.jnt_qposadr[model.joint(n).id] for n in robot.joint_names])
        self.object_names = [model.body(b).name for b in range(model.nbody)
                             if model.body_jntnum[b] == 1 and model.body_parentid[b] == 0 and b != pelvis
                             and model.jnt_type[model.body_jntadr[b]] == mj.mjtJoint.mjJNT_FREE]
        self._object_adr = {n: int(model.jnt_qposadr[model.body(n).jntadr[0]]) for n in self.object_names}

    def _on_objects(self, channel, data) -> None:
        msg = self.session.types.sim_objects_t.decode(data)
        self._objects[int(msg.tick)] = msg
        if len(self._objects) > 64:           # only the states still pending need theirs
            for tick in sorted(self._objects)[:-32]:
                del self._objects[tick]

    def _wait_for_policy(self) -> None:
        s = self.session
        if not s.pump(stop_before=lambda msg: s.policy_start_t is not None):
            raise SimError("the session ended before the policy took over")
        self._objects_before = self._objects_for(s.next_state)

    def _objects_for(self, state):
        msg = self._objects.get(int(state.tick))
        if msg is None:
            raise SimError(f"no sim_objects_t for robot state tick {state.tick} on {OBJECTS_TOPIC} "
                           "(is the bridge publishing objects?)")
        return msg

    # ------------------------------------------------------------------ the World protocol
    def _policy_time(self, state) -> float:
        return float(state.sim_time) - self.session.policy_start_t

    def observe(self) -> Observation:
        state = self.session.next_state
        objects = self._objects_for(state)
        quat = self._pelvis_quat(state)
        base = (float(state.base_pos[0]), float(state.base_pos[1]), float(state.base_pos[2]), yaw_from_quat(quat))
        return Observation(self._policy_time(state), np.asarray(state.q, float), base,
                           (str(objects.held[0]), str(objects.held[1])), lambda: self._sync(state, objects))

    def _pelvis_quat(self, state) -> np.ndarray:
        from handoff_tools.sim.render import pelvis_quat_from_imu
        return pelvis_quat_from_imu(state.imu_quat, self._imu_in_pelvis)

    def _sync(self, state, objects):
        """The world as the robot link and the bridge's objects describe it, for the head camera."""
        qpos = self.data.qpos
        a = self._root_adr
        qpos[a:a + 3] = state.base_pos
        qpos[a + 3:a + 7] = self._pelvis_quat(state)
        qpos[self._hinge_adr] = state.q
        for name, pose in zip(objects.names, objects.pose):
            adr = self._object_adr.get(name)
            if adr is not None:
                qpos[adr:adr + 7] = pose
        self._mj.mj_forward(self.model, self.data)
        return self.data

    def send(self, output: Output) -> None:
        command = [float(v) for v in output.command]
        if len(command) != 10 or not all(math.isfinite(v) for v in command):
            raise SimError(f"the planner produced a bad command {command}")
        self.source.command = tuple(command)
        msg = self.session.types.gripper_t()
        state = self.session.next_state
        msg.utime = int(state.utime)
        msg.seq = self._gripper_seq
        msg.close_left, msg.close_right = bool(output.grip_left), bool(output.grip_right)
        self._gripper_seq += 1
        # Published before the state's command is: the bridge applies it on this same tick.
        self.session.lc.publish(GRIPPER_TOPIC, msg.encode())

    def advance(self) -> None:
        s = self.session
        self._objects_before = self._objects_for(s.next_state)
        target = self._policy_time(s.next_state) + COMMAND_PERIOD_S - 0.5 / s.opts.physics_hz
        if not s.pump(stop_before=lambda msg: self._policy_time(msg) >= target):
            raise SimError("the sim session ended during the trial")

    def push(self, force, duration_s: float) -> None:
        state = self.session.next_state
        self.session._publish_operator("push", int(state.utime), [*(float(f) for f in force), float(duration_s)])

    def objects(self) -> dict[str, ObjectState]:
        now = self._objects_for(self.session.next_state)
        before = {n: p for n, p in zip(self._objects_before.names, self._objects_before.pose)}
        held = set(now.held)
        out = {}
        for name, pose in zip(now.names, now.pose):
            p = np.asarray(pose[:3], float)
            p0 = np.asarray(before.get(name, pose)[:3], float)
            out[name] = ObjectState(p, float(np.linalg.norm(p - p0) / COMMAND_PERIOD_S), name in held,
                                    tuple(float(v) for v in pose[3:7]))
        return out

    def close(self) -> dict | None:
        """Damp, stop the runtime and the bridge, close the log; the run report when asked for."""
        s = self.session
        if getattr(self, "_closed", False):
            return None
        self._closed = True
        report = None
        try:
            if s.next_state is not None and not s.finished:
                # End on a tick of our choosing, as `handoff sim --lockstep` does.
                s.opts.duration_s = 0.0
                s.pump()
        finally:
            s.close()
        if s.opts.report_path:
            report = s._finish()
        return report


def run_lcm(spec, seed: int, policy: str, out_dir: Path, instruction: str | None = None, llm=None, on_step=None,
            perception_config=None):
    """One seed of a task through handoff-runtime over LCM (lockstep): (TrialResult, world, report)."""
    from handoff_tools.planner.perception import PerceptionConfig
    from handoff_tools.tasks.trial import run_trial, trial_scene

    scene, scene_xml = trial_scene(spec, seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    world = LcmWorld(scene_xml, policy, out_dir / f"seed{seed}.lcmlog", out_dir / f"seed{seed}_run.json")
    try:
        result = run_trial(world, spec, scene, seed, instruction or spec.instruction, policy, llm=llm,
                           perception_config=perception_config or PerceptionConfig(), on_step=on_step)
    finally:
        report = world.close()
    return result, world, report
