"""The planner's runner: atomic tasks -> the 10-D command (50 Hz) plus the grippers.

One `PlanRunner` serves both execution modes: `step(obs)` is called every 0.02 s of sim
time with what the robot link reports (joint angles, base odometry, what each gripper
holds, and a MuJoCo `MjData` synchronised to the world for the head camera), and returns
the command to send. In-process (tasks/inprocess.py) the caller advances the episode
stepper 10 ticks between calls; over LCM (tasks/lcm_world.py) the planner process calls it
on every 10th robot state and publishes command_t and gripper_t.

Per atomic task:
  go_to   perceive the target, walk (tracker) to its stand-off, re-perceiving at
          `PerceptionConfig.rate_hz` (the waypoint carried by odometry in between)
  pick    walk so the object sits at the hand's grasp spot, re-perceive (phase change),
          the pick skill's phases; after `grasp` the hand must hold the object
  place   walk to the target (carry speed), re-perceive, the place skill's phases;
          after `release` the hand must be empty
  hand_off  step back from the table (the receiving hand rises in front of the body), the
          hand-off skill; the receiver must hold it, the giver not
A hand that took an object from the top has its wrist targets corrected on the measured hand
(the IK leaves it pointing down; `_hand_correction`), so the object goes where the skill planned;
a hand holding one from the side gets the same correction while it places, when the other
hand holds an object too.
An object that is not in view is searched for by turning in place (one full turn).
Any PlannerError ends the plan: the robot is brought to a safe hold (zero velocity, arms
to the hold pose, grippers kept as they are, so a held object is not dropped) and the
error's message is the failure reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Iterator

import numpy as np

from handoff_tools.planner import skills as sk
from handoff_tools.planner.detector import words
from handoff_tools.planner.errors import PerceptionError, PlannerError, SkillError
from handoff_tools.planner.kinematics import joint_map
from handoff_tools.planner.perception import Perception
from handoff_tools.planner.pose2d import Pose2D, wrap_angle
from handoff_tools.planner.tasks import GoTo, Hand, HandOff, Pick, Place, Plan
from handoff_tools.planner.skills import _hands
from handoff_tools.planner.waypoint_tracker import TrackerConfig, VelocityLimits, Waypoint, WaypointTracker
from handoff_tools.run_protocol import COMMAND_PERIOD_S

# Phases whose wrist targets sit at the object or the place spot (the rest are body-relative).
WORLD_ANCHORED = {sk.Phase.SQUAT, sk.Phase.REACH, sk.Phase.APPROACH, sk.Phase.GRASP, sk.Phase.LIFT,
                  sk.Phase.ABOVE, sk.Phase.LOWER, sk.Phase.RELEASE, sk.Phase.RETREAT}


class RunnerError(PlannerError):
    """The plan could not be carried out (the message is the failure reason)."""


@dataclass
class Observation:
    t: float                              # sim time since the policy took over, s
    q: np.ndarray                         # motor-order joint angles
    base: tuple[float, float, float, float]   # odometry: x, y, z, yaw (world)
    held: tuple[str, str]                 # body each hand holds ("" none): left, right
    data_fn: Callable[[], object]         # -> MjData of the world now (head camera)


@dataclass
class Output:
    command: list[float]
    grip_left: bool
    grip_right: bool


@dataclass(frozen=True)
class RunnerConfig:
    grasp_offset_y_m: float = 0.12      # the object this far to the grasping hand's side at the grasp
    grasp_distance_m: float = 0.32      # pelvis -> object centre at the grasp (along the heading)
    place_distance_m: float = 0.32
    go_to_stand_off_m: float = 0.45
    carry_speed: float = 0.6            # velocity limits scale while holding something
    walk_timeout_s: float = 30.0
    scan_rate_rad_s: float = 0.6        # turning in place to find an object not in view
    scan_look_period_s: float = 1.0
    min_speed: float = 0.15             # walking commands are at least this (m/s, rad/s)
    raise_s: float = 1.0                # wrists up to the grasp height before the reach
    # The wrists are raised this much farther back than the grasp stand-off, then the robot
    # steps in: a hand rising at the grasp stand-off meets the underside of the table's edge
    # (the hanging hand reaches ~0.28 m ahead of the pelvis, the edge is ~0.2 m ahead).
    raise_back_m: float = 0.15
    raise_above_m: float = 0.02         # and this much above the grasp height: clear of the table top
    step_in_timeout_s: float = 8.0
    step_in_accept_m: float = 0.12      # still this far from the grasp stand-off after the timeout: go on
    confirm_heading_rad: float = 0.3    # a target found at the edge of the view is looked at again once this well faced
    arrival_rechecks: int = 2           # looks on arrival that may send the robot on again
    settle_s: float = 0.6               # standing still before a re-perception and a skill
    hold_s: float = 1.5                 # the safe hold's arm motion
    back_off_m: float = 0.25            # stepped back before a hand-off: the free hand rises clear of the table
    back_off_speed: float = 0.2
    back_off_timeout_s: float = 6.0
    # Hand-off: the receiving palm is servoed, on the measured joint angles, to `handoff_clear_m`
    # above the top of the object the giver holds (its place in the giver's hand is known from
    # the pick). The command carries no hand orientation, so an open-loop wrist target leaves
    # the palm several cm from where the wrist correction puts it; the grasp needs 5 cm.
    handoff_clear_m: float = 0.015
    # The giver's palm during the hand-off: low in front of the giver's side, where both arms
    # track their targets within a cm standing (higher, at the chest, the receiving arm
    # folds against its elbow limit and the two arms shove each other).
    handoff_point: tuple[float, float, float] = (0.26, -0.05, 0.10)
    handoff_gain: float = 0.02          # integral gain per 0.02 s step (the arm lags ~0.3 s: keep it slow)
    handoff_max_correction_m: float = 0.05
    handoff_tolerance_m: float = 0.015
    handoff_servo_timeout_s: float = 3.0
    # The received object's lowest point this high in the pelvis frame while carried: 8 cm over a
    # table top the standing robot reaches (0.86 m, the pelvis at 0.76 m), as for a picked one.
    handoff_carry_bottom_m: float = 0.18
    # ... with the receiving palm at this forward and outward offset (pelvis frame, mirrored for the
    # right hand): closer in, the box hanging below the palm hid the pad from the head camera
    # and its estimate came out 13 cm off.
    handoff_carry_xy: tuple[float, float] = (0.28, 0.12)
    handoff_giver_carry: tuple[float, float, float] = (0.28, 0.12, 0.24)   # the pick's carry before a hand-off
    hand_correction_rate: float = 0.1       # low-pass per 0.02 s step of the measured-hand correction
    hand_correction_max_m: float = 0.12
    # A hand holding a box from the side while the other hand holds one too gets the
    # measured-hand correction while it places (not while it carries): with both arms loaded the
    # placing hand pitches up as it lowers and, on the level model, set its box down tilted and
    # off the spot. Over the whole carry the correction turned the arm enough to tilt the box
    # ~45 deg; for a single side-held box while placing it tipped the squatting robot over
    # (squat-pick 8/10 -> 4/10, even capped at 1 cm), so a lone hand keeps the level model.
    place_hand_correction: bool = True
    skill: sk.SkillConfig = field(default_factory=sk.SkillConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)


@dataclass
class PhaseRecord:
    name: str
    start_s: float
    end_s: float | None = None


class PalmKinematics:
    """Palm poses (position, rotation) in the pelvis frame from the measured joint angles: a
    private MjData of the world's model, as the camera chain; proprioception only."""

    SITES = {Hand.LEFT: "left_palm", Hand.RIGHT: "right_palm"}

    def __init__(self, model, pelvis_body: str = "pelvis"):
        import mujoco

        self._mujoco, self.model = mujoco, model
        self._data = mujoco.MjData(model)
        self._pelvis = model.body(pelvis_body).id
        self._sites = {h: model.site(n).id for h, n in self.SITES.items()}
        self._hinges = {model.joint(j).name: model.jnt_qposadr[j] for j in range(model.njnt)
                        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE}

    def palms(self, joint_pos: dict[str, float]) -> dict[Hand, tuple[np.ndarray, np.ndarray]]:
        d = self._data
        d.qpos[:] = self.model.qpos0
        for name, angle in joint_pos.items():
            if name in self._hinges:
                d.qpos[self._hinges[name]] = angle
        self._mujoco.mj_kinematics(self.model, d)
        rp, pp = d.xmat[self._pelvis].reshape(3, 3), d.xpos[self._pelvis]
        return {h: (rp.T @ (d.site_xpos[i] - pp), rp.T @ d.site_xmat[i].reshape(3, 3))
                for h, i in self._sites.items()}


def held_geometry(centre: np.ndarray, up: np.ndarray, palm: np.ndarray, size) -> tuple[np.ndarray, float]:
    """For a box of full `size` held with its centre at `centre` and its z axis along `up`: (the
    centre minus the palm, how far its lowest point is below the palm). The lowest point of a
    tilted box is its centre lowered by the half height along the tilt and the half width across
    it (the wider side: the yaw about its axis is not known from the up axis alone)."""
    up = np.asarray(up, float) / max(float(np.linalg.norm(up)), 1e-9)
    tilt = math.sqrt(max(0.0, 1.0 - up[2] ** 2))
    lowest = float(centre[2]) - abs(up[2]) * size[2] / 2.0 - tilt * max(size[0], size[1]) / 2.0
    return np.asarray(centre, float) - np.asarray(palm, float), float(palm[2]) - lowest


@dataclass(frozen=True)
class InHand:
    """Where a held object sits in the holding hand's palm frame: its centre and its up axis."""
    centre: np.ndarray
    up: np.ndarray
    size: tuple


class PlanRunner:
    def __init__(self, plan: Plan, perception: Perception, joint_names, config: RunnerConfig = RunnerConfig(),
                 limits: VelocityLimits | None = None):
        self.plan = plan
        self.perception = perception
        self.joint_names = list(joint_names)
        self.cfg = config
        self.limits = limits or config.tracker.limits
        self.upper = config.skill.rest_pose()
        self.grips = [False, False]
        self.phases: list[PhaseRecord] = []
        self.failure: str | None = None
        self.done = False
        self.obs: Observation | None = None
        self.sightings: list = []       # (t, query, Sighting) for drawing
        # hand -> (object label, size, its centre's height above the palm) of what the hand holds
        self.holding: dict[Hand, tuple[str, tuple, float]] = {}
        self.in_hand: dict[Hand, InHand] = {}
        self._hand_corrected: set[Hand] = set()      # hands whose wrist targets get the measured-hand correction
        self._hand_offsets: dict[Hand, np.ndarray] = {}
        self._palm_trims: dict[Hand, np.ndarray] = {}
        self._fk: PalmKinematics | None = None
        self._searched = False      # whether the last _find had to turn to find its target
        self._gen: Iterator[Output] | None = None

    # -------------------------------------------------------------- the 50 Hz step
    def step(self, obs: Observation) -> Output:
        self.obs = obs
        if self._gen is None:
            self._gen = self._run()
        try:
            return next(self._gen)
        except StopIteration:
            self.done = True
            return self._hold_output()
        except PlannerError as exc:
            self._fail(str(exc))
            return next(self._gen)

    def _fail(self, reason: str) -> None:
        self.failure = reason
        self._end_phase()
        self._begin_phase("safe_hold")
        self._gen = self._safe_hold()

    def _hold_output(self) -> Output:
        return self._emit(self.upper)

    def _out(self, vx=0.0, vy=0.0, wz=0.0) -> Output:
        return self._emit(self.upper, vx, vy, wz)

    def _emit(self, cmd: sk.UpperBodyCommand, vx=0.0, vy=0.0, wz=0.0) -> Output:
        """The output for `cmd`, with the measured-hand wrist correction for the hands that need it."""
        for hand in list(self._hand_corrected):
            closed = self.grips[0 if hand is Hand.LEFT else 1]
            offset = self._hand_correction(hand, cmd.wrist(hand), fade=not closed)
            if not closed and float(np.linalg.norm(offset)) < 1e-3:
                self._hand_corrected.discard(hand)      # let go and faded: back to the level-gripper model
                self._hand_offsets.pop(hand, None)
                self._palm_trims.pop(hand, None)
            cmd = cmd.with_hand(hand, cmd.wrist(hand) + offset)
        return Output(cmd.command(vx, vy, wz), *self.grips)

    def _hand_correction(self, hand: Hand, wrist: np.ndarray, fade: bool = False) -> np.ndarray:
        """The wrist targets assume a level gripper (palm `gripper_offset_m` ahead of the wrist along
        the approach), but the command carries no orientation and after taking an object from the
        top the arm's IK leaves the hand pointing down, its palm (and the object) ~10 cm below
        where that model puts it. For such a hand the wrist target is moved by the difference
        between the modelled and the measured wrist -> palm vector (forward kinematics of the
        measured joints), low-passed and bounded, plus a slow trim on the palm's remaining error,
        so that the palm lands where planned. After the release the offset fades out (`fade`).
        A hand holding a box from the side gets it only while it places with the other hand
        loaded too (`place_hand_correction`)."""
        arm = self.cfg.skill.arm
        old = self._hand_offsets.get(hand, np.zeros(3))
        trim = self._palm_trims.get(hand, np.zeros(3))
        if fade:
            goal = np.zeros(3)
            trim = trim * (1.0 - self.cfg.hand_correction_rate)
        else:
            palm, rot = self._palms()[hand]
            goal = arm.measured_hand_offset(hand, wrist, rot[:, 0])
            # What the hand's direction does not explain (the loaded arm lagging its target) is
            # trimmed slowly on the palm's error, as in the hand-off's receive servo.
            planned = np.asarray(wrist, float) + arm.gripper_offset_m * arm.approach(hand, wrist)
            limit = self.cfg.handoff_max_correction_m
            trim = np.clip(trim + self.cfg.handoff_gain * (planned - palm), -limit, limit)
        self._palm_trims[hand] = trim
        new = old + self.cfg.hand_correction_rate * (goal - old)
        limit = self.cfg.hand_correction_max_m
        new = np.clip(new, -limit, limit)
        self._hand_offsets[hand] = new
        return new + trim

    def _begin_phase(self, name: str) -> None:
        self.phases.append(PhaseRecord(name, self.obs.t))

    def _end_phase(self) -> None:
        if self.phases and self.phases[-1].end_s is None:
            self.phases[-1].end_s = self.obs.t

    def _run(self) -> Iterator[Output]:
        for task in self.plan.tasks:
            if isinstance(task, GoTo):
                yield from self._walk_to(task.target, self.cfg.go_to_stand_off_m, 0.0, "go_to")
            elif isinstance(task, Pick):
                yield from self._pick(task)
            elif isinstance(task, Place):
                yield from self._place(task)
            elif isinstance(task, HandOff):
                yield from self._hand_off(task)
        self._begin_phase("rest")
        yield from self._settle(1.0)
        self._end_phase()

    def _safe_hold(self) -> Iterator[Output]:
        start = self.upper
        rest = self.cfg.skill.rest_pose()
        # The arms go to the hold pose except a hand that holds something keeps its place.
        target = rest
        for i, hand in enumerate((Hand.LEFT, Hand.RIGHT)):
            if self.grips[i]:
                target = target.with_hand(hand, start.wrist(hand))
        steps = max(1, int(round(self.cfg.hold_s / COMMAND_PERIOD_S)))
        for k in range(1, steps + 1):
            s = sk.min_jerk(k / steps)
            self.upper = sk.UpperBodyCommand(start.z + s * (target.z - start.z), sk._blend(start.left, target.left, s),
                                             sk._blend(start.right, target.right, s))
            yield self._out()
        self._end_phase()
        self.done = True
        while True:
            yield self._out()

    # -------------------------------------------------------------- perception
    def _pose(self) -> Pose2D:
        x, y, _, yaw = self.obs.base
        return Pose2D(x, y, yaw)

    def _look(self, query: str):
        """One perception tick; returns (sighting, world centre xyz)."""
        obs = self.obs
        sighting = self.perception.look(obs.data_fn(), joint_map(self.joint_names, obs.q), query, obs.t)
        self.sightings.append((obs.t, query, sighting))
        centre = sighting.estimate.centre
        xy = self._pose().apply(centre[:2])
        return sighting, np.array([xy[0], xy[1], centre[2] + obs.base[2]])

    def _find(self, query: str):
        """Look; if not in view, turn in place looking every scan period, one full turn at most.
        A detector with a closed vocabulary (the segmentation stand-in) rejects an unknown
        object at once instead of searching for it."""
        known = getattr(self.perception.detector, "objects", None)
        if known is not None and not any(words(query) <= o.words for o in known):
            raise PerceptionError(f"unknown object '{query}': the detector has no such label (it knows "
                                  f"{', '.join(sorted(o.name for o in known))})")
        self._searched = False
        try:
            return self._look(query)
        except PerceptionError:
            pass
        self._searched = True
        turned, last_look, yaw = 0.0, self.obs.t, self.obs.base[3]
        while True:
            yield self._out(wz=self.cfg.scan_rate_rad_s)
            turned += abs(wrap_angle(self.obs.base[3] - yaw))
            yaw = self.obs.base[3]
            if self.obs.t - last_look >= self.cfg.scan_look_period_s:
                last_look = self.obs.t
                try:
                    found = self._look(query)
                    yield from self._settle(0.4)
                    return found
                except PerceptionError:
                    if turned >= 2.0 * math.pi:
                        raise PerceptionError(f"'{query}' is out of view: not seen by the head camera after "
                                              "a full turn in place") from None

    def _perceive(self, task_name: str, query: str):
        """The `task_name:perceive` phase: find `query`; returns (its sighting, the odometry pose
        it was seen from, which anchors targets fixed in the world)."""
        self._begin_phase(f"{task_name}:perceive")
        sighting, _ = yield from self._find(query)
        anchor = self._pose()
        self._end_phase()
        return sighting, anchor

    # -------------------------------------------------------------- walking
    def _settle(self, seconds: float) -> Iterator[Output]:
        for _ in range(max(1, int(round(seconds / COMMAND_PERIOD_S)))):
            yield self._out()

    def _walk_to(self, query: str, stand_off: float, lateral: float, phase: str,
                 step: str = "walk", timeout_s: float | None = None, accept_m: float = 0.0,
                 heading: float | None = None) -> Iterator[Output]:
        """Walk until `query` is `stand_off` ahead and `lateral` to the left (pelvis frame), facing
        `heading` (world yaw; default: the direction it was first seen in), fixed in the world so
        re-perception moves only the point. Returns the heading."""
        self._begin_phase(f"{phase}:{step}")
        found = yield from self._find(query)
        _, world = found
        here = self._pose()
        fixed_heading = heading is not None
        if heading is None:
            heading = math.atan2(world[1] - here.y, world[0] - here.x)
        # A target found by turning is first seen at the edge of the view and estimated from its
        # visible part, ~10 cm off: it is looked at again once the robot faces it, and on arrival
        # (if it is then out of the release tolerance, the robot walks on).
        confirm = self._searched
        rechecks = self.cfg.arrival_rechecks if self._searched else 0
        holding = any(self.grips)
        limits = self.limits.scaled(self.cfg.carry_speed) if holding else self.limits
        tracker = WaypointTracker(TrackerConfig(**{**self.cfg.tracker.__dict__, "stand_off_m": stand_off,
                                                   "limits": limits}))
        side = np.array([-math.sin(heading), math.cos(heading)])
        start = self.obs.t
        while True:
            facing = abs(wrap_angle(heading - self.obs.base[3])) < self.cfg.confirm_heading_rad
            if self.perception.is_due(self.obs.t) or (confirm and facing):
                try:
                    _, world = self._look(query)
                    if confirm and facing:
                        confirm = False
                        if not fixed_heading:
                            heading = math.atan2(world[1] - here.y, world[0] - here.x)
                            side = np.array([-math.sin(heading), math.cos(heading)])
                except PerceptionError:
                    pass   # keep the odometry-carried waypoint; close objects can leave the view
            pose = self._pose()
            # Aim `lateral` beside the target, arriving along `heading`: the target then lies
            # `stand_off` ahead and `lateral` to the right of the pelvis.
            aim = pose.inverse().apply(world[:2] + lateral * side)
            out = tracker.update(Waypoint(float(aim[0]), float(aim[1]), wrap_angle(heading - pose.yaw)))
            if out.arrived:
                # Stopped, the walker still turns and drifts for a moment (up to 0.2 rad): settle,
                # and for a searched-for target look again and walk on if it is not where it should be.
                yield from self._settle(self.cfg.settle_s)
                if rechecks <= 0:
                    break
                rechecks -= 1
                try:
                    _, world = self._look(query)
                except PerceptionError:
                    pass
                pose = self._pose()
                aim = pose.inverse().apply(world[:2] + lateral * side)
                goal, turn = tracker.errors(Waypoint(float(aim[0]), float(aim[1]), wrap_angle(heading - pose.yaw)))
                tol = tracker.config
                if float(np.linalg.norm(goal)) <= tol.release_factor * tol.position_tolerance_m and \
                        abs(turn) <= tol.release_factor * tol.heading_tolerance_rad:
                    break
                tracker.reset()
                continue
            limit = self.cfg.walk_timeout_s if timeout_s is None else timeout_s
            if self.obs.t - start > limit:
                if out.position_error <= accept_m:
                    # Close enough: the skill re-perceives and plans from where it stands.
                    yield from self._settle(self.cfg.settle_s)
                    break
                raise RunnerError(f"could not reach '{query}' within {limit:.0f} s "
                                  f"({out.position_error:.2f} m away)")
            yield self._out(*self._above_gate(out))
        self._end_phase()
        return heading

    def _above_gate(self, out) -> tuple[float, float, float]:
        """The tracker's command raised to at least `min_speed`: the whole-body controller
        treats a velocity below its gate (0.1) as standing and stops stepping, so the last
        centimetres would never be walked."""
        v = np.array([out.vx, out.vy])
        speed, wz = float(np.linalg.norm(v)), out.wz
        floor = self.cfg.min_speed
        if out.position_error > self.cfg.tracker.position_tolerance_m and 1e-9 < speed < floor:
            v *= floor / speed
        elif speed < floor and abs(out.heading_error) > self.cfg.tracker.heading_tolerance_rad and abs(wz) < floor:
            wz = math.copysign(floor, wz if wz != 0.0 else out.heading_error)
        return float(v[0]), float(v[1]), float(wz)

    # -------------------------------------------------------------- skills
    def _skill(self, skill, name: str, after: dict[sk.Phase, Callable[[], None]] | None = None,
               anchor: Pose2D | None = None,
               during: dict[sk.Phase, Callable[[], None]] | None = None,
               skill_cfg: sk.SkillConfig | None = None) -> Iterator[Output]:
        """Play the skill's phases. With `anchor` (the pose at the sighting), the phases whose
        targets are fixed in the world (at the object or the spot) are corrected for the
        pelvis's drift since then: the stepping-in-place walker turns ~0.1 rad in a few s.
        `during[phase]` runs on every tick of that phase (before its command), `after[phase]`
        once at its end."""
        start = self.upper
        skill_cfg = skill_cfg or self.cfg.skill
        frames = sk.keyframes(skill, start, skill_cfg)
        for frame in frames:
            self._begin_phase(f"{name}:{frame.phase.value}")
            steps = max(1, int(round(frame.duration_s / COMMAND_PERIOD_S)))
            for k in range(1, steps + 1):
                if during and frame.phase in during:
                    during[frame.phase]()
                cmd = sk.command_at(skill, frame.phase, k * COMMAND_PERIOD_S, start, skill_cfg)
                self.upper = cmd
                self.grips = [cmd.grip_left, cmd.grip_right]
                if anchor is not None and frame.phase in WORLD_ANCHORED:
                    yield self._emit(self._drift_corrected(cmd, anchor))
                else:
                    yield self._out()
            self._end_phase()
            if after and frame.phase in after:
                after[frame.phase]()

    def _drift_corrected(self, cmd: sk.UpperBodyCommand, anchor: Pose2D) -> sk.UpperBodyCommand:
        delta = anchor.inverse().compose(self._pose())      # the pelvis now, in the sighting's frame
        back = delta.inverse()
        out = cmd
        for hand in (Hand.LEFT, Hand.RIGHT):
            w = cmd.wrist(hand)
            xy = back.apply(w[:2])
            out = out.with_hand(hand, (float(xy[0]), float(xy[1]), float(w[2])))
        return out

    def _squat_depth(self, hand: Hand, height: float, size) -> float:
        """How far the pick will lower the pelvis for an object at pelvis-frame `height`, as if
        it already stood at the grasp spot (the robot is still farther back)."""
        y = self._side_offset(hand)
        target = sk.ObjectTarget((self.cfg.grasp_distance_m, -y, height), tuple(size), self.obs.base[2])
        frames = sk.keyframes(sk.PickSkill(hand, target), self.upper, self.cfg.skill)
        return max(0.0, self.upper.z - frames[0].command.z) if frames[0].phase is sk.Phase.SQUAT else 0.0

    def _raise_hands(self, hand: Hand, height: float, free_too: bool = False) -> Iterator[Output]:
        """Lift the acting wrists to the grasp height close to the body before reaching forward,
        so the hand does not sweep into the front of the table the object stands on."""
        self._begin_phase("pick:raise")
        start, target = self.upper, self.upper
        for h in (Hand.LEFT, Hand.RIGHT) if free_too else _hands(hand):
            hold = self.cfg.skill.hold(h)
            target = target.with_hand(h, (float(hold[0]), float(hold[1]), height))
        steps = int(round(self.cfg.raise_s / COMMAND_PERIOD_S))
        for k in range(1, steps + 1):
            s = sk.min_jerk(k / steps)
            self.upper = sk.UpperBodyCommand(start.z, sk._blend(start.left, target.left, s),
                                             sk._blend(start.right, target.right, s), *self.grips)
            yield self._out()
        self._end_phase()

    def _palms(self) -> dict[Hand, tuple[np.ndarray, np.ndarray]]:
        if self._fk is None:
            self._fk = PalmKinematics(self.perception.chain.model)
        return self._fk.palms(joint_map(self.joint_names, self.obs.q))

    def _record_in_hand(self, hand: Hand, centre_at_sighting: np.ndarray, size, anchor: Pose2D,
                        pelvis_z: float) -> None:
        """The object's centre (perceived before the grasp, carried into the pelvis frame now)
        in the palm frame of the hand that just grasped it; the object stood upright."""
        back = anchor.inverse().compose(self._pose()).inverse()
        xy = back.apply(np.asarray(centre_at_sighting[:2], float))
        centre = np.array([xy[0], xy[1], centre_at_sighting[2] + pelvis_z - self.obs.base[2]])
        palm, rot = self._palms()[hand]
        self.in_hand[hand] = InHand(rot.T @ (centre - palm), rot.T @ np.array([0.0, 0.0, 1.0]), tuple(size))

    def _held_object(self, hand: Hand, palms) -> tuple[np.ndarray, np.ndarray]:
        """(centre, up axis) in the pelvis frame now of what `hand` holds."""
        held = self.in_hand[hand]
        palm, rot = palms[hand]
        return palm + rot @ held.centre, rot @ held.up

    def _hand_indices(self, hand: Hand) -> list[int]:
        return [0, 1] if hand is Hand.BOTH else [0 if hand is Hand.LEFT else 1]

    def _check_held(self, hand: Hand, name: str, held: bool, what: str) -> None:
        for i in self._hand_indices(hand):
            side = "left" if i == 0 else "right"
            if held and self.obs.held[i] != name:
                raise RunnerError(f"{what}: the {side} hand did not grasp '{name}'"
                                  + (f" (it holds '{self.obs.held[i]}')" if self.obs.held[i] else ""))
            if not held and self.obs.held[i] == name:
                raise RunnerError(f"{what}: the {side} hand still holds '{name}'")

    def _side_offset(self, hand: Hand) -> float:
        """Where the object should sit sideways: to the grasping hand's side, centred for both."""
        return {Hand.LEFT: -1.0, Hand.RIGHT: 1.0, Hand.BOTH: 0.0}[hand] * self.cfg.grasp_offset_y_m

    def _pick(self, task: Pick) -> Iterator[Output]:
        side = self._side_offset(task.hand)
        low = self.cfg.skill.handoff_grasp_low_m if self._hands_off_next(task) else 0.0
        if self.cfg.raise_back_m > 0.0:
            heading = yield from self._walk_to(task.object, self.cfg.grasp_distance_m + self.cfg.raise_back_m, side,
                                               "pick")
            est = (yield from self._perceive("pick", task.object))[0].estimate
            height = float(est.centre[2]) - low + self.cfg.raise_above_m
            # A squat lowers the wrists with the pelvis: raise them that much higher, the free
            # hand too, so that squatting does not put them on the table top or the hips.
            dz = self._squat_depth(task.hand, height, est.size)
            yield from self._raise_hands(task.hand, height + dz, free_too=dz > 0.0)
        if self.cfg.raise_back_m > 0.0:
            # With raised hands the last centimetres can stall against the table's edge. Straight
            # in along the walk's heading: the bearing from the raise point, with the object
            # held to one side, is ~0.25 rad off it, and turning and strafing that much with
            # raised arms stalled 8-15 cm short of the grasp spot.
            yield from self._walk_to(task.object, self.cfg.grasp_distance_m, side, "pick", "step_in",
                                     self.cfg.step_in_timeout_s, self.cfg.step_in_accept_m, heading)
        else:
            yield from self._walk_to(task.object, self.cfg.grasp_distance_m, side, "pick")
        sighting, anchor = yield from self._perceive("pick", task.object)
        est = sighting.estimate
        grasp = np.array(est.centre, float)
        grasp[2] -= low        # leave the top free for the hand that will take it
        target = sk.ObjectTarget(tuple(grasp), tuple(est.size), self.obs.base[2])
        if self.cfg.raise_back_m <= 0.0:
            yield from self._raise_hands(task.hand, float(grasp[2]))
        for h in _hands(task.hand):
            self.holding[h] = (est.label, tuple(est.size), low)
        pelvis_z = self.obs.base[2]

        def engaging() -> None:
            # The object's place in the hand is taken the tick the grasp engages, while it still
            # rests where it was perceived: by the end of the phase the arm may have turned it.
            if task.hand is not Hand.BOTH and task.hand not in self.in_hand and \
                    all(self.obs.held[i] == est.label for i in self._hand_indices(task.hand)):
                self._record_in_hand(task.hand, np.asarray(est.centre, float), est.size, anchor, pelvis_z)

        def grasped() -> None:
            self._check_held(task.hand, est.label, True, "pick")
            if task.hand is not Hand.BOTH and task.hand not in self.in_hand:
                self._record_in_hand(task.hand, np.asarray(est.centre, float), est.size, anchor, pelvis_z)

        self.in_hand.pop(task.hand, None)
        skill_cfg = self.cfg.skill
        if low > 0.0:
            # Carried on to a hand-off: forward and to the side, where the giver's hand stays level
            # on the way to the hand-off point and the box upright in it.
            x, y, z = self.cfg.handoff_giver_carry
            skill_cfg = replace(skill_cfg, **{f"carry_{task.hand.value}": (x, y if task.hand is Hand.LEFT else -y, z)})
        yield from self._skill(sk.PickSkill(task.hand, target), "pick", {sk.Phase.GRASP: grasped}, anchor,
                               during={sk.Phase.GRASP: engaging}, skill_cfg=skill_cfg)

    def _place(self, task: Place) -> Iterator[Output]:
        yield from self._walk_to(task.target, self.cfg.place_distance_m, self._side_offset(task.hand), "place")
        sighting, anchor = yield from self._perceive("place", task.target)
        est = sighting.estimate
        spot = np.array([float(est.centre[0]), float(est.centre[1]), float(est.upper[2])])
        name, size, above_palm = self.holding.get(_hands(task.hand)[0], (task.object, (0.06, 0.06, 0.12), 0.0))
        if task.hand in self.in_hand:
            # Where the object sits in the hand now (it may hang tilted or off the palm): the palm
            # goes where the object's centre lands on the spot and its lowest point just above it.
            palms = self._palms()
            offset, below = held_geometry(*self._held_object(task.hand, palms), palms[task.hand][0], size)
            spot[:2] -= offset[:2]
            above_palm = size[2] / 2.0 - below
        target = sk.PlaceTarget(tuple(float(v) for v in spot), size, self.obs.base[2], held_above_palm_m=above_palm)
        if self.cfg.place_hand_correction and task.hand is not Hand.BOTH and task.hand.other() in self.holding \
                and task.hand not in self._hand_corrected:
            self._hand_corrected.add(task.hand)
        yield from self._skill(sk.PlaceSkill(task.hand, target), "place",
                               {sk.Phase.RELEASE: lambda: self._check_held(task.hand, name, False, "place")},
                               anchor)
        for h in _hands(task.hand):
            self.in_hand.pop(h, None)
            self.holding.pop(h, None)

    def _back_off(self, distance: float) -> Iterator[Output]:
        """Walk straight back `distance` (odometry), e.g. away from the table before a hand-off."""
        self._begin_phase("hand_off:back_off")
        start, t0 = self._pose(), self.obs.t
        while math.hypot(self.obs.base[0] - start.x, self.obs.base[1] - start.y) < distance:
            if self.obs.t - t0 > self.cfg.back_off_timeout_s:
                raise RunnerError(f"could not step back {distance:.2f} m within {self.cfg.back_off_timeout_s:.0f} s")
            yield self._out(vx=-self.cfg.back_off_speed)
        yield from self._settle(self.cfg.settle_s)
        self._end_phase()

    def _hands_off_next(self, task: Pick) -> bool:
        """Whether the task after this pick hands the object over from the picking hand."""
        tasks = self.plan.tasks
        i = next(k for k, t in enumerate(tasks) if t is task)
        nxt = tasks[i + 1] if i + 1 < len(tasks) else None
        return isinstance(nxt, HandOff) and nxt.from_hand is task.hand

    def _hand_off(self, task: HandOff) -> Iterator[Output]:
        giver, receiver = task.from_hand, task.to_hand
        name, size, _ = self.holding.pop(giver, (task.object, (0.06, 0.06, 0.12), 0.0))
        if giver not in self.in_hand:
            raise RunnerError(f"hand-off: the {giver.value} hand holds no object it picked")
        yield from self._back_off(self.cfg.back_off_m)
        point = np.array(self.cfg.handoff_point) * [1.0, 1.0 if giver is Hand.RIGHT else -1.0, 1.0]
        skill = sk.HandOffSkill(giver, receiver, tuple(float(v) for v in point))
        frames = {f.phase: f for f in sk.keyframes(skill, self.upper, self.cfg.skill)}
        for phase in (sk.Phase.MEET, sk.Phase.PRESENT):
            yield from self._play("hand_off", phase, frames[phase].duration_s, frames[phase].command)
        # The receiver comes over the object from where it waited, servoed on its palm.
        pre = frames[sk.Phase.MEET].command.wrist(receiver) - frames[sk.Phase.RECEIVE].command.wrist(receiver)
        yield from self._receive(giver, receiver, pre, frames[sk.Phase.RECEIVE].duration_s,
                                 frames[sk.Phase.GRASP].duration_s, name)
        palms = self._palms()
        centre, up = self._held_object(giver, palms)
        palm, rot = palms[receiver]
        self.in_hand[receiver] = InHand(rot.T @ (centre - palm), rot.T @ up, size)
        # The receiver holds it from the top: its centre hangs below the palm (for the place).
        self.holding[receiver] = (name, size, float(centre[2] - palm[2]))
        _, hang = held_geometry(centre, up, palm, size)
        self._hand_corrected.add(receiver)
        del self.in_hand[giver]
        self.grips[0 if giver is Hand.LEFT else 1] = False
        self.upper = self.upper.with_hand(giver, grip=False)
        yield from self._play("hand_off", sk.Phase.RELEASE, frames[sk.Phase.RELEASE].duration_s, self.upper)
        self._check_held(giver, name, False, "hand-off")
        yield from self._play("hand_off", sk.Phase.RETREAT, frames[sk.Phase.RETREAT].duration_s,
                              self.upper.with_hand(giver, self.cfg.skill.hold(giver)))
        x, y = self.cfg.handoff_carry_xy
        carry = np.array([x, y if receiver is Hand.LEFT else -y, self.cfg.handoff_carry_bottom_m + hang])
        yield from self._play("hand_off", sk.Phase.CARRY, frames[sk.Phase.CARRY].duration_s,
                              self.upper.with_hand(receiver, self.cfg.skill.arm.wrist_for_palm(receiver, carry)))

    def _play(self, name: str, phase: sk.Phase, duration: float, target: sk.UpperBodyCommand) -> Iterator[Output]:
        """Move from the current command to `target` (min-jerk); grippers take the target's at once."""
        self._begin_phase(f"{name}:{phase.value}")
        start = self.upper
        self.grips = [target.grip_left, target.grip_right]
        steps = max(1, int(round(duration / COMMAND_PERIOD_S)))
        for k in range(1, steps + 1):
            s = sk.min_jerk(k / steps)
            self.upper = sk.UpperBodyCommand(start.z + s * (target.z - start.z), sk._blend(start.left, target.left, s),
                                             sk._blend(start.right, target.right, s), *self.grips)
            yield self._out()
        self._end_phase()

    def _receive(self, giver: Hand, receiver: Hand, pre: np.ndarray, receive_s: float, grasp_s: float,
                 name: str) -> Iterator[Output]:
        """Servo the receiving palm to just above the held object's top (from `pre`, the meet's
        offset, to none over `receive_s`), then close it there and wait for the grasp."""
        cfg = self.cfg
        arm = cfg.skill.arm
        corr = np.zeros(3)
        r = 0 if receiver is Hand.LEFT else 1
        self._begin_phase("hand_off:receive")
        ramp = max(1, int(round(receive_s / COMMAND_PERIOD_S)))
        limit = ramp + int(round(cfg.handoff_servo_timeout_s / COMMAND_PERIOD_S))
        settled, k, error = 0, 0, float("inf")
        closing_at = None
        grasp_steps = max(1, int(round(grasp_s / COMMAND_PERIOD_S)))
        while True:
            k += 1
            palms = self._palms()
            centre, up = self._held_object(giver, palms)
            top = centre + up * (self.in_hand[giver].size[2] / 2.0)
            s = sk.min_jerk(min(k / ramp, 1.0))
            desired = top + [0.0, 0.0, cfg.handoff_clear_m]
            err = desired - palms[receiver][0]
            corr = np.clip(corr + cfg.handoff_gain * err, -cfg.handoff_max_correction_m, cfg.handoff_max_correction_m)
            wrist = desired - arm.gripper_offset_m * palms[receiver][1][:, 0] + (1.0 - s) * pre + corr
            self.upper = self.upper.with_hand(receiver, tuple(wrist))
            error = float(np.linalg.norm(err))
            if closing_at is None:
                settled = settled + 1 if (k >= ramp and error < cfg.handoff_tolerance_m) else 0
                if settled >= 5 or k >= limit:
                    self._end_phase()
                    self._begin_phase("hand_off:grasp")
                    self.grips[r] = True
                    self.upper = self.upper.with_hand(receiver, grip=True)
                    closing_at = k
            elif self.obs.held[r] == name or k - closing_at >= grasp_steps:
                break
            yield self._out()
        self._end_phase()
        if self.obs.held[r] != name:
            raise RunnerError(f"hand-off: the {receiver.value} hand did not grasp '{name}' (its palm "
                              f"{error * 100:.1f} cm from its spot above the object)")


__all__ = ["Observation", "Output", "PlanRunner", "RunnerConfig", "RunnerError", "SkillError"]
