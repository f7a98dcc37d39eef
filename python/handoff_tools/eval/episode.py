"""In-process evaluation episodes: MuJoCo physics + the C++ controller (bindings).

The loop reproduces `handoff sim --lockstep` without LCM, in one process:

  * physics: the scene of `handoff_tools.sim.scene` (the bridge's MJCF), 500 Hz, one
    physics step per controller tick, the bridge's split stepping (mj_step1 before the
    state is read, so sensors describe the state the controller sees);
  * motors: the bridge's law  tau = kp (q* - q) + kd (dq* - dq) + tau_ff  clamped at the
    effort limit, damping (-kd dq) until the first joint command;
  * stand-up and commands: the run protocol of `handoff_tools.run_protocol`: `start` at
    t = 0, the controller's STAND_UP interpolation hanging on the bridge's elastic band,
    the band released on the tick the controller reports POLICY (what `handoff sim` does
    with `band_off`), `set_command` at 50 Hz of sim time, (0, 0, 0, hold[3:]) before POLICY.

An optional arm adapter (e.g. the differential-IK head, `ik_adapter.DiffIKArms`) runs
at the policy rate and replaces the arm joints' position targets in the controller's
JointCommand before it reaches the motor law; legs and waist stay the policy's.

Wrist positions are the origins of the `left/right_wrist_yaw_link` bodies in the pelvis
frame: the point the policy contracts' default wrist command is the FK of (the
holosoma contract's hold (0.097, +-0.214, -0.024) is exactly that point), so targets and
measurements use one convention.

Everything is deterministic: same inputs -> bit-identical traces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from handoff_tools import run_protocol
from handoff_tools.errors import HandoffError
from handoff_tools.geometry import quat_to_matrix, yaw_from_matrix
from handoff_tools.paths import BUILD_DIR, ROBOT_YAML, SIM_RUNTIME_YAML

DEFAULT_ROBOT_YAML = ROBOT_YAML
DEFAULT_RUNTIME_YAML = SIM_RUNTIME_YAML
DEFAULT_SCENE_XML = BUILD_DIR / "scene" / "g1_scene.xml"
EVAL_SCENE_XML = BUILD_DIR / "eval" / "g1_scene.xml"

FALL_HEIGHT_M = 0.45               # pelvis below this = fallen
WRIST_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")


class EpisodeError(HandoffError, RuntimeError):
    """The episode cannot be built or run (scene, motors, stand-up never reaching POLICY)."""


class ArmAdapter(Protocol):
    """Replaces the arm joint targets; called once per policy step in POLICY mode."""
    arm_motor_indices: np.ndarray

    def reset(self, q_motor: np.ndarray) -> None: ...
    def set_targets(self, left: np.ndarray, right: np.ndarray) -> None: ...
    def step(self, q_motor: np.ndarray) -> np.ndarray: ...


def ensure_scene(robot_yaml: Path = DEFAULT_ROBOT_YAML, scene_xml: Path | None = None) -> Path:
    """The scene MJCF: the given one, the bridge's build/scene one, or one built for eval."""
    if scene_xml is not None:
        return Path(scene_xml)
    if DEFAULT_SCENE_XML.is_file():
        return DEFAULT_SCENE_XML
    if not EVAL_SCENE_XML.is_file():
        from handoff_tools.sim.scene import build_scene
        build_scene(robot_yaml, EVAL_SCENE_XML, timestep=0.002)
    return EVAL_SCENE_XML


@dataclass
class Trace:
    """Per-tick record (after each physics step) from the moment recording started."""
    t: np.ndarray              # (N,) sim time [s] since the policy took over
    base_pos: np.ndarray       # (N, 3) world
    base_quat: np.ndarray      # (N, 4) wxyz world
    twist: np.ndarray          # (N, 3) [vx, vy, wz] in the yaw (heading) frame
    wrist_left: np.ndarray     # (N, 3) pelvis frame
    wrist_right: np.ndarray    # (N, 3) pelvis frame
    mode: np.ndarray           # (N,) controller mode (int)
    fell: bool

    def window(self, t0: float, t1: float) -> np.ndarray:
        """Boolean mask of samples with t0 <= t < t1."""
        return (self.t >= t0 - 1e-9) & (self.t < t1 - 1e-9)


@dataclass
class EpisodeConfig:
    policy: str = "holosoma-g1-walk"
    robot_yaml: Path = DEFAULT_ROBOT_YAML
    runtime_yaml: Path = DEFAULT_RUNTIME_YAML
    scene_xml: Path | None = None
    physics_hz: int = 500
    # The bridge's band (read from the bindings when a config is made).
    band_stiffness: float = field(default_factory=lambda: run_protocol.BAND_STIFFNESS)
    band_damping: float = field(default_factory=lambda: run_protocol.BAND_DAMPING)
    band_height: float = field(default_factory=lambda: run_protocol.BAND_HEIGHT)
    fall_height_m: float = FALL_HEIGHT_M
    # One configured Controller per Episode, re-initialised by `activate()` each reset
    # (bit-identical trials, tests/python/test_eval_episode.py); False = configure a fresh
    # Controller every reset (rebuilds the ONNX session: ~0.2-1.2 s per trial).
    reuse_controller: bool = True
    # Step in C++ (`_runtime.EpisodeStepper`: the bridge's MujocoSim + the Controller,
    # N ticks per call, Python only at the planner/policy rate); False = the Python tick
    # loop `_tick()`. Same physics (trajectories agree to ~1e-13, tests/python/
    # test_eval_stepper.py) as long as the band's levelling torque is off, as below.
    cpp_stepper: bool = True
    # The bridge's band also levels the pelvis during stand-up (run_protocol's
    # BAND_LEVEL_STIFFNESS, BAND_LEVEL_DAMPING); the Python loop never had it, and the
    # published eval numbers were produced without it, so it stays off here (0 = off).
    # With the bridge's values the robot enters POLICY at the same tick but in a different
    # posture, and the trials' drift/errors change by cm (C++ path only).
    band_level_stiffness: float = 0.0
    band_level_damping: float = 0.0
    # The deploy CoP filter (runtime_yaml's controller.cop_filter.enabled) overridden:
    # None keeps the file's setting (eval.parallel.EpisodeSpec decides per controller).
    cop_filter: bool | None = None


class Episode:
    """One robot, one controller, one physics world; `reset()` starts a fresh episode."""

    def __init__(self, config: EpisodeConfig | None = None, adapter_factory: Callable | None = None):
        import mujoco

        from handoff_tools import _runtime as rt
        from handoff_tools.policy.registry import resolve_policy

        self.cfg = cfg = config or EpisodeConfig()
        self._mj = mujoco
        self._rt = rt
        self.robot = rt.RobotConfig.load(str(cfg.robot_yaml))
        self.contract_path = Path(resolve_policy(cfg.policy))
        self.contract = rt.PolicyContract.load(str(self.contract_path))
        self.controller_config = rt.RuntimeFile.load(str(cfg.runtime_yaml)).controller
        if cfg.cop_filter is not None:
            self.controller_config.cop_filter.enabled = bool(cfg.cop_filter)
        if abs(self.controller_config.tracker_rate_hz - cfg.physics_hz) > 1e-9:
            raise EpisodeError("the episode steps physics once per tracker tick: physics_hz must equal "
                               f"tracker_rate_hz ({self.controller_config.tracker_rate_hz})")
        self.decimation = int(round(self.contract.control_period_s * cfg.physics_hz))
        self.hold = self._hold_command()

        self.model = mujoco.MjModel.from_xml_path(str(ensure_scene(Path(cfg.robot_yaml), cfg.scene_xml)))
        self.num_inputs = self.model.nu + 6
        self.model.opt.timestep = 1.0 / cfg.physics_hz
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = list(self.robot.joint_names)
        self.n = len(names)
        joints = [m.joint(nm).id for nm in names]
        self.qadr = np.array([m.jnt_qposadr[j] for j in joints])
        self.dadr = np.array([m.jnt_dofadr[j] for j in joints])
        # Contiguous address ranges (the G1 scene's case) read as slices: cheaper.
        if np.array_equal(self.qadr, np.arange(self.qadr[0], self.qadr[0] + self.n)):
            self.qadr = slice(int(self.qadr[0]), int(self.qadr[0]) + self.n)
        if np.array_equal(self.dadr, np.arange(self.dadr[0], self.dadr[0] + self.n)):
            self.dadr = slice(int(self.dadr[0]), int(self.dadr[0]) + self.n)
        act = []
        for j in joints:
            a = [i for i in range(m.nu) if m.actuator_trnid[i, 0] == j]
            if not a:
                raise EpisodeError(f"no motor for joint {m.joint(j).name}")
            act.append(a[0])
        self.act = np.array(act)
        self.motor_order_actuators = bool(np.array_equal(self.act, np.arange(self.n)) and m.nu == self.n)
        self.effort = np.array([m.actuator_ctrlrange[a, 1] for a in self.act])
        from handoff_tools.config_fields import load_yaml
        ry = load_yaml(cfg.robot_yaml)
        self.damping_kd = np.array([float(j["kd"]) for j in ry["joints"]]) * self.controller_config.damping_kd_scale
        self.pelvis = m.body(self.robot_root_body(ry)).id
        root_joint = m.body_jntadr[self.pelvis]
        self.root_q = m.jnt_qposadr[root_joint]
        self.root_v = m.jnt_dofadr[root_joint]
        self.wrists = [m.body(b).id for b in WRIST_BODIES]
        self.key = m.key("stand").id

        def sensor(name: str) -> slice:
            s = m.sensor(name)
            return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))
        self.s_quat, self.s_gyro, self.s_acc = (sensor("handoff_imu_quat"), sensor("handoff_imu_gyro"),
                                                sensor("handoff_imu_accel"))
        self.scene_xml = ensure_scene(Path(cfg.robot_yaml), cfg.scene_xml)
        self.adapter = adapter_factory(self) if adapter_factory is not None else None
        # An adapter that runs inside the C++ stepper needs no Python calls per policy step.
        self.in_stepper_adapter = bool(cfg.cpp_stepper and getattr(self.adapter, "runs_in_stepper", False))
        self.wrist_command = (np.array(self.hold[4:7]), np.array(self.hold[7:10]))
        self.period_ns = int(round(1e9 / cfg.physics_hz))
        self.neg_effort = -self.effort
        self.pre_policy_command = np.array(run_protocol.pre_policy_command(self.hold))
        self.command_period = run_protocol.command_period_ticks(cfg.physics_hz)
        self.ctl = None
        self.stepper = None

    @staticmethod
    def robot_root_body(ry: dict) -> str:
        return str((ry.get("root") or {}).get("body", "pelvis"))

    def _hold_command(self) -> np.ndarray:
        from handoff_tools.policy.contract import load_contract
        return np.array(load_contract(self.contract_path).command.hold, dtype=float)

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        """Fresh physics at the stand keyframe, a re-initialised controller, band anchored above.

        The controller is configured once (ONNX session, stages) and `activate(0)` resets
        all its run state (safety, fault monitor, command gate, tracker; observation
        history, last action and policy tick on entering POLICY), so a reused controller
        behaves exactly as a fresh one (`reuse_controller=False` builds a fresh one)."""
        mj = self._mj
        mj.mj_resetDataKeyframe(self.model, self.data, self.key)
        mj.mj_forward(self.model, self.data)
        if self.ctl is None or not self.cfg.reuse_controller:
            self.ctl = self._rt.Controller()
            self.ctl.configure(self.robot, self.contract, self.controller_config)
        self.ctl.activate(0)
        self.state = self._rt.RobotState(self.n)
        self.tick = 0
        self.tau = np.zeros(self.n)
        self.have_command = False
        self.band = True
        self.band_anchor = self.data.qpos[self.root_q:self.root_q + 3].copy() + [0, 0, self.cfg.band_height]
        self.policy_start_tick: int | None = None
        self.command = self.pre_policy_command.copy()
        self.arm_q: np.ndarray | None = None
        if self.cfg.cpp_stepper:
            self._reset_stepper()
        self.ctl.request("start", 0)

    def _reset_stepper(self) -> None:
        cfg = self.cfg
        if self.stepper is None or self._stepper_ctl is not self.ctl:
            self.stepper = self._rt.EpisodeStepper(
                self.ctl, self.robot, str(self.scene_xml), rate_hz=float(cfg.physics_hz),
                band_stiffness=cfg.band_stiffness, band_damping=cfg.band_damping, band_height=cfg.band_height,
                band_level_stiffness=cfg.band_level_stiffness, band_level_damping=cfg.band_level_damping,
                record_bodies=list(WRIST_BODIES), command_period_ticks=self.command_period)
            self._stepper_ctl = self.ctl
            if self.in_stepper_adapter:
                self.adapter.attach(self.stepper, self.decimation)
            elif self.adapter is not None:
                self.stepper.set_arm_indices([int(i) for i in self.adapter.arm_motor_indices])
        s = self.stepper
        s.reset()
        s.set_pre_policy_command(self.pre_policy_command)
        s.set_command(self.command)

    @property
    def qpos(self) -> np.ndarray:
        """MuJoCo qpos of whichever world is stepping (a copy for the C++ stepper)."""
        return self.stepper.qpos if self.cfg.cpp_stepper else self.data.qpos

    @property
    def xfrc_applied(self) -> np.ndarray:
        return self.stepper.xfrc_applied if self.cfg.cpp_stepper else self.data.xfrc_applied

    def set_command(self, command) -> None:
        """The planner command from now on (10-D; shorter = prefix over the hold)."""
        c = np.array(self.hold, dtype=float)
        c[:len(command)] = command
        self.command = c
        if self.stepper is not None:
            self.stepper.set_command(c)
        if self.adapter is not None:
            self.adapter.set_targets(c[4:7], c[7:10])

    @property
    def policy_time(self) -> float:
        if self.policy_start_tick is None:
            return -1.0
        return (self.tick - self.policy_start_tick) / self.cfg.physics_hz

    # ------------------------------------------------------------------ the tick
    def _tick(self) -> None:
        mj, d, st = self._mj, self.data, self.state
        period_ns = self.period_ns
        t_ns = self.tick * period_ns
        sd = d.sensordata
        st.time_ns = t_ns
        st.tick = self.tick
        st.imu_quat_wxyz = sd[self.s_quat]
        st.imu_gyro = sd[self.s_gyro]
        st.imu_accel = sd[self.s_acc]
        q = d.qpos[self.qadr]
        dq = d.qvel[self.dadr]
        st.q = q
        st.dq = dq
        st.tau = self.tau
        started = self.policy_start_tick is not None
        if self.tick % self.command_period == 0:
            self.ctl.set_command(self.command if started else self.pre_policy_command, t_ns)
        cmd = self.ctl.update(t_ns, period_ns, st)
        if not started and int(self.ctl.mode) == run_protocol.POLICY_MODE:
            # `handoff sim` sends band_off when it sees POLICY; the bridge applies it before
            # the next physics step.
            self.policy_start_tick = self.tick
            started = True
            self.band = False
            d.xfrc_applied[self.pelvis] = 0.0
            if self.adapter is not None:
                self.adapter.reset(q)
                self.adapter.set_targets(self.command[4:7], self.command[7:10])
        kp = cmd.kp
        if kp.size == 0:
            tau = -self.damping_kd * dq
        else:
            qt = cmd.q
            if self.adapter is not None and started:
                if (self.tick - self.policy_start_tick) % self.decimation == 0 or self.arm_q is None:
                    self.arm_q = self.adapter.step(q)
                qt[self.adapter.arm_motor_indices] = self.arm_q
            qt -= q
            qt *= kp
            v = cmd.dq
            v -= dq
            v *= cmd.kd
            qt += v
            qt += cmd.tau_ff
            tau = qt
        np.minimum(tau, self.effort, out=tau)
        np.maximum(tau, self.neg_effort, out=tau)
        self.tau = tau
        if self.motor_order_actuators:
            d.ctrl[:] = tau
        else:
            d.ctrl[self.act] = tau
        if self.band:
            p = d.qpos[self.root_q:self.root_q + 3]
            v = d.qvel[self.root_v:self.root_v + 3]
            dx = self.band_anchor - p
            dist = math.sqrt(dx @ dx)
            f = np.zeros(6)
            if dist > 1e-9:
                u = dx / dist
                f[:3] = (self.cfg.band_stiffness * (dist - self.cfg.band_height) - self.cfg.band_damping * (v @ u)) * u
            d.xfrc_applied[self.pelvis] = f
        mj.mj_step2(self.model, d)
        mj.mj_step1(self.model, d)
        self.tick += 1

    # ------------------------------------------------------------------ C++ stepping
    def _advance(self, n: int, buf: np.ndarray | None = None, modes: np.ndarray | None = None,
                 inputs: np.ndarray | None = None, command_at: Callable | None = None,
                 until_policy: bool = False) -> int:
        """`n` ticks of `_tick()`'s sequence, stepped in C++ between the points where Python
        has work: a planner command every `command_period` ticks (when `command_at` is given),
        the arm adapter every policy step, and the POLICY-entry tick (the stepper pauses there
        after controller.update so the adapter's first targets apply on that tick, as in
        `_tick()`). Rows i of buf (n x 19), modes, inputs (n x nu+6) get tick i.
        Returns the ticks run (fewer only with `until_policy`, which stops after the entry tick)."""
        s, dec, cp = self.stepper, self.decimation, self.command_period
        ad = None if self.in_stepper_adapter else self.adapter
        i = 0
        while i < n:
            tick, start = self.tick, self.policy_start_tick
            if command_at is not None and tick % cp == 0:
                self.set_command(command_at(self.policy_time))
            k = n - i
            if command_at is not None:
                k = min(k, cp - tick % cp)
            if ad is not None and start is not None:
                phase = (tick - start) % dec
                if phase == 0:
                    self.arm_q = ad.step(s.q)
                    s.set_arm_targets(self.arm_q, self.arm_q.size)
                k = min(k, dec - phase)
            i += s.advance(k, start is None, None if buf is None else buf[i:], None if modes is None else modes[i:],
                           None if inputs is None else inputs[i:])
            self.tick = s.tick
            if start is None and s.pending:
                # The POLICY-entry tick: band already released by the stepper.
                self.policy_start_tick = s.policy_start_tick
                self.band = False
                if ad is not None:
                    q = s.q
                    ad.reset(q)
                    ad.set_targets(self.command[4:7], self.command[7:10])
                    self.arm_q = ad.step(q)
                    s.set_arm_targets(self.arm_q, self.arm_q.size)
                i += s.advance(1, False, None if buf is None else buf[i:], None if modes is None else modes[i:],
                               None if inputs is None else inputs[i:])
                self.tick = s.tick
                if until_policy:
                    return i
        return i

    def stand_up(self) -> None:
        """reset() then tick until POLICY (band released there). Raises if it never comes."""
        self.reset()
        deadline_s = run_protocol.stand_up_deadline_s(self.controller_config.stand_up_duration_s)
        limit = int(deadline_s * self.cfg.physics_hz)
        if self.cfg.cpp_stepper:
            self._advance(limit + 1, until_policy=True)
            if self.policy_start_tick is None:
                raise EpisodeError(f"controller did not reach POLICY within {limit} ticks (mode {self.ctl.mode})")
            return
        while self.policy_start_tick is None:
            if self.tick > limit:
                raise EpisodeError(f"controller did not reach POLICY within {limit} ticks (mode {self.ctl.mode})")
            self._tick()

    def run(self, duration_s: float, command_at: Callable[[float], np.ndarray] | None = None,
            record: bool = True) -> Trace | None:
        """Tick for `duration_s` of sim time in POLICY. `command_at(t_policy)` is asked at
        the planner rate (50 Hz); None keeps the current command."""
        n = int(round(duration_s * self.cfg.physics_hz))
        d = self.data
        buf = np.empty((n, 19)) if record else None
        modes = np.empty(n, dtype=np.int8) if record else None
        rq, rv = self.root_q, self.root_v
        lw, rw = self.wrists
        t0 = self.policy_time
        if self.cfg.cpp_stepper:
            self._advance(n, buf, modes, command_at=command_at)
            if not record:
                return None
            t = t0 + (np.arange(n) + 1) / self.cfg.physics_hz
            return trace_from_buffer(t, buf, modes, self.cfg.fall_height_m)
        for i in range(n):
            if command_at is not None and self.tick % self.command_period == 0:
                self.set_command(command_at(self.policy_time))
            self._tick()
            if record:
                row = buf[i]
                row[0:7] = d.qpos[rq:rq + 7]
                row[7:13] = d.qvel[rv:rv + 6]
                row[13:16] = d.xpos[lw]
                row[16:19] = d.xpos[rw]
                modes[i] = int(self.ctl.mode)
        if not record:
            return None
        t = t0 + (np.arange(n) + 1) / self.cfg.physics_hz
        return trace_from_buffer(t, buf, modes, self.cfg.fall_height_m)


def trace_from_buffer(t: np.ndarray, buf: np.ndarray, modes: np.ndarray, fall_height_m: float) -> Trace:
    """Columns: 0:3 pelvis pos, 3:7 quat wxyz, 7:10 linear velocity (world), 10:13 angular
    velocity (local, MuJoCo free joint), 13:16 / 16:19 wrist origins (world)."""
    pos, quat = buf[:, 0:3], buf[:, 3:7]
    R = quat_to_matrix(quat, normalize=False)      # the physics' own unit quaternions
    w_world = np.einsum("nij,nj->ni", R, buf[:, 10:13])
    yaw = yaw_from_matrix(R)
    from handoff_tools.eval.metrics import yaw_frame_twist
    twist = yaw_frame_twist(buf[:, 7:10], yaw, w_world[:, 2])
    RT = np.transpose(R, (0, 2, 1))
    left = np.einsum("nij,nj->ni", RT, buf[:, 13:16] - pos)
    right = np.einsum("nij,nj->ni", RT, buf[:, 16:19] - pos)
    fell = bool(np.any(pos[:, 2] < fall_height_m) or np.any(modes == run_protocol.DAMP_MODE))
    return Trace(t, pos.copy(), quat.copy(), twist, left, right, modes, fell)


def concat_traces(traces: list[Trace]) -> Trace:
    return Trace(*(np.concatenate([getattr(tr, f) for tr in traces]) for f in
                   ("t", "base_pos", "base_quat", "twist", "wrist_left", "wrist_right", "mode")),
                 fell=any(tr.fell for tr in traces))
