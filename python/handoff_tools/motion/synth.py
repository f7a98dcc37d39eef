"""Procedural G1 clips (feet planted, minimum-jerk timing, Pinocchio IK) for tests and early
WBC-teacher data.

Kinds (`handoff motion synth KIND`):

* ``squat``          deep squat that sits back (pelvis behind the ankles, torso upright) so its
                     bottom violates the CoP margin - the offline filter's test case.
* ``reach``          one-handed forward reach (``side`` = right by default).
* ``reach2``         two-handed reach, targets mirrored about the sagittal plane.
* ``squat-reach``    the squat with a one-handed reach at the bottom (``squat-reach2``: two hands).
                     Sits back like ``squat``, so it also violates the margin.
* ``bimanual-hold``  both palms to the sides of a box (``width`` apart, centred at ``target``)
                     in front of the torso: approach a pre-grasp ``clearance`` outside the box,
                     close in, hold, open, retract.

Method. The pelvis follows a scripted pose; each leg's 6 joints are solved by damped
Gauss-Newton on its ankle-roll frame pose, held at the initial stance (so the feet stay planted
to the solver tolerance); each arm's 4 joints (shoulder pitch/roll/yaw, elbow; wrists and waist
stay at the default pose) by damped least squares on the palm position, warm-started from the
previous frame. Every phase transition is a minimum-jerk blend (zero velocity and acceleration
at both ends); joints are clamped to the model limits; velocities come from
`clip.from_root_and_joints` (central differences of the positions).

Timing: pad, move, hold, move back, pad (bimanual: pad, approach, close, hold, open, retract,
pad). ``duration`` (s, total) sets the hold to what is left after the fixed phases, or scales
the fixed phases down when less than ``MIN_HOLD`` would be left.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handoff_tools.geometry import pitch_quat
from handoff_tools.motion.clip import Clip, from_root_and_joints
from handoff_tools.motion.kinematics import G1Kinematics, default_kinematics

LEGS = {
    "left": ["left_hip_pitch_joint", "left_hip_roll_joint", "left_hip_yaw_joint", "left_knee_joint",
             "left_ankle_pitch_joint", "left_ankle_roll_joint"],
    "right": ["right_hip_pitch_joint", "right_hip_roll_joint", "right_hip_yaw_joint", "right_knee_joint",
              "right_ankle_pitch_joint", "right_ankle_roll_joint"],
}
ARMS = {
    "left": ["left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint", "left_elbow_joint"],
    "right": ["right_shoulder_pitch_joint", "right_shoulder_roll_joint", "right_shoulder_yaw_joint",
              "right_elbow_joint"],
}

KINDS = ("squat", "reach", "reach2", "squat-reach", "squat-reach2", "bimanual-hold")
ALIASES = {"squat_reach": "squat-reach", "squat_reach2": "squat-reach2", "bimanual_hold": "bimanual-hold"}
MIN_HOLD = 0.2                       # s
# Palm offsets from the standing rest palm (m): forward, toward the midline, up. Within the
# arm's reach (~0.40 m from the shoulder) with waist and wrists at the default pose.
DEFAULT_REACH = (0.15, 0.05, 0.10)         # forward, belly height
DEFAULT_SQUAT_REACH = (0.10, -0.02, None)  # forward-low, just outside the knee; z = 0.16 - depth
DEFAULT_BOX = (0.32, 0.0, 0.90)      # box centre in the stance frame (m; soles at z = 0)
DEFAULT_WIDTH = 0.30                 # m between the palms while holding
DEFAULT_CLEARANCE = 0.08             # m per side outside the box before closing in


def min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def profile(t, t_down, t_hold, t_up, t_pad):
    """0 -> 1 -> 0 with minimum-jerk transitions and padding before/after."""
    a = min_jerk((t - t_pad) / t_down)
    b = min_jerk((t - t_pad - t_down - t_hold) / t_up)
    return a - b


class LegIK:
    def __init__(self, kin: G1Kinematics):
        import pinocchio as pin

        self.kin, self.pin = kin, pin
        self.cols = {side: [kin.v_idx[kin.joint_names.index(n)] for n in names] for side, names in LEGS.items()}
        self.qcols = {side: [kin.q_idx[kin.joint_names.index(n)] for n in names] for side, names in LEGS.items()}
        self.arm_cols = {side: [kin.v_idx[kin.joint_names.index(n)] for n in names] for side, names in ARMS.items()}
        self.arm_qcols = {side: [kin.q_idx[kin.joint_names.index(n)] for n in names] for side, names in ARMS.items()}
        m = kin.model
        self.palm = {s: m.getFrameId(f"{s}_palm") for s in ("left", "right")}
        self.lo, self.hi = m.lowerPositionLimit, m.upperPositionLimit

    def solve(self, q, feet_targets, palm_targets=None, iters=50, tol=1e-9, damping=1e-6,
              palm_tol=1e-6, palm_iters=200):
        """Joints of q (base held) so the ankle-roll frames reach feet_targets (pin.SE3 pair)
        and palms (dict side -> world xyz) their targets. Legs converge to `tol` (pose error);
        arms to `palm_tol` (m) within `palm_iters`, best effort at the joint limits."""
        pin, m, d, kin = self.pin, self.kin.model, self.kin.data, self.kin
        q = q.copy()
        palm_targets = palm_targets or {}
        n_iter = palm_iters if palm_targets else iters
        for it in range(n_iter):
            pin.forwardKinematics(m, d, q)
            pin.updateFramePlacements(m, d)
            pin.computeJointJacobians(m, d, q)
            v = np.zeros(m.nv)
            worst = 0.0
            for k, side in enumerate(("left", "right")):
                f = kin.foot_frames[k]
                err = pin.log6(d.oMf[f].inverse() * feet_targets[k]).vector
                J = pin.getFrameJacobian(m, d, f, pin.LOCAL)[:, self.cols[side]]
                v[self.cols[side]] = np.linalg.solve(J.T @ J + damping * np.eye(6), J.T @ err)
                worst = max(worst, np.abs(err).max())
            arm_worst = 0.0
            for side, target in palm_targets.items():
                f = self.palm[side]
                err = np.asarray(target) - d.oMf[f].translation
                J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)[:3, self.arm_cols[side]]
                dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err)
                n = np.abs(dq).max()
                v[self.arm_cols[side]] = dq if n <= 0.2 else dq * (0.2 / n)  # rad per iteration
                arm_worst = max(arm_worst, np.abs(err).max())
            if worst < tol and arm_worst < palm_tol:
                break
            q = pin.integrate(m, q, v)
            q[7:] = np.clip(q[7:], self.lo[7:], self.hi[7:])
        return q

    def palm_positions(self, q):
        pin, m, d = self.pin, self.kin.model, self.kin.data
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        return {s: d.oMf[f].translation.copy() for s, f in self.palm.items()}


def _stance(kin: G1Kinematics):
    """Default pose with the soles on z = 0; returns (q, feet SE3 pair)."""
    q = kin.q_pin([0, 0, 0.76], [1, 0, 0, 0], kin.default_pose)
    K = kin.frame(q)
    q[2] -= K.corners[:, 2].min()
    K = kin.frame(q)
    return q, [kin.data.oMf[f].copy() for f in kin.foot_frames]


@dataclass
class SynthInfo:
    """What the generator asked for: per-frame palm targets (world), the hold frames
    [start, end) during which every target is fully applied, and the phase table."""
    kind: str
    fps: float
    hold: tuple
    palm_targets: dict = field(default_factory=dict)   # side -> [T, 3]
    phases: list = field(default_factory=list)         # (name, t_start, t_end) in s
    squat: bool = False


def _phase_table(names_durs, hold_name, duration):
    """Durations with the hold set from `duration` (total) when given."""
    if duration is not None:
        fixed = sum(d for n, d in names_durs if n != hold_name)
        left = duration - fixed
        if left >= MIN_HOLD:
            names_durs = [(n, left if n == hold_name else d) for n, d in names_durs]
        else:
            scale = (duration - MIN_HOLD) / fixed
            if scale < 0.2:
                raise ValueError(f"duration {duration:g} s too short for this clip (need >= "
                                 f"{MIN_HOLD + 0.2 * fixed:.2f} s)")
            names_durs = [(n, MIN_HOLD if n == hold_name else d * scale) for n, d in names_durs]
    t, out = 0.0, []
    for n, d in names_durs:
        out.append((n, t, t + d))
        t += d
    return out


def _ramp(t, phases, up, down):
    """min-jerk 0 -> 1 over phase `up`, 1 -> 0 over phase `down`."""
    p = {n: (a, b) for n, a, b in phases}
    a0, a1 = p[up]
    b0, b1 = p[down]
    return min_jerk((t - a0) / (a1 - a0)) - min_jerk((t - b0) / (b1 - b0))


def synth_with_info(kind: str = "squat", fps: float = 50.0, depth: float = 0.36, sit_back: float | None = None,
                    hold_s: float = 1.0, duration: float | None = None, target=None, side: str = "right",
                    width: float = DEFAULT_WIDTH, clearance: float = DEFAULT_CLEARANCE,
                    kin: G1Kinematics | None = None) -> tuple[Clip, SynthInfo]:
    """See the module docstring. depth: pelvis drop (m); sit_back: pelvis shift behind the
    stance (m) at the bottom (default 0.13, squat-reach 0.16: the reach moves the CoM forward and
    the clip is still meant to violate the margin); target: reach kinds - palm offset from its rest position (forward,
    toward the midline, up; m; mirrored for the left hand), bimanual-hold - box centre in the
    stance frame (m)."""
    kind = ALIASES.get(kind, kind)
    if kind not in KINDS:
        raise ValueError(f"unknown synth kind {kind!r} ({', '.join(KINDS)})")
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    kin = kin or default_kinematics()
    ik = LegIK(kin)
    q0, feet = _stance(kin)
    squat = kind in ("squat", "squat-reach", "squat-reach2")
    if sit_back is None:
        sit_back = 0.13 if kind == "squat" else 0.16
    bimanual = kind == "bimanual-hold"
    if bimanual:
        table = [("pad", 0.4), ("approach", 1.2), ("close", 0.5), ("hold", hold_s), ("open", 0.5),
                 ("retract", 1.2), ("pad_end", 0.4)]
    else:
        table = [("pad", 0.4), ("down", 1.4), ("hold", hold_s), ("up", 1.4), ("pad_end", 0.4)]
    phases = _phase_table(table, "hold", duration)
    T = int(round(phases[-1][2] * fps))
    ts = np.arange(T) / fps
    p = {n: (a, b) for n, a, b in phases}
    hold = (int(np.ceil(p["hold"][0] * fps - 1e-9)), int(np.floor(p["hold"][1] * fps + 1e-9)) + 1)
    hold = (hold[0], min(hold[1], T))

    palm0 = ik.palm_positions(q0)
    hands = {"reach": [side], "squat-reach": [side], "reach2": ["right", "left"],
             "squat-reach2": ["right", "left"], "bimanual-hold": ["right", "left"], "squat": []}[kind]
    mirror = {"right": np.array([1.0, 1.0, 1.0]), "left": np.array([1.0, -1.0, 1.0])}
    if not bimanual:
        if target is None:
            off = np.array(DEFAULT_SQUAT_REACH[:2] + (0.16 - depth,)) if squat else np.array(DEFAULT_REACH)
        else:
            off = np.asarray(target, dtype=float).reshape(3)
        goal = {h: palm0[h] + off * mirror[h] for h in hands}
    else:
        centre = np.asarray(DEFAULT_BOX if target is None else target, dtype=float).reshape(3)
        half = 0.5 * width
        grasp = {"right": centre - [0, half, 0], "left": centre + [0, half, 0]}
        pre = {"right": centre - [0, half + clearance, 0], "left": centre + [0, half + clearance, 0]}

    root_pos, root_quat, joints = [], [], []
    targets = {h: np.empty((T, 3)) for h in hands}
    q = q0.copy()
    for i, t in enumerate(ts):
        base = q0[:3].copy()
        pitch = 0.0
        if bimanual:
            a = _ramp(t, phases, "approach", "retract")
            g = _ramp(t, phases, "close", "open")
            palms = {h: palm0[h] + a * (pre[h] - palm0[h]) + g * (grasp[h] - pre[h]) for h in hands}
        else:
            s = _ramp(t, phases, "down", "up")
            if squat:
                base[2] -= depth * s
                base[0] -= sit_back * s
                pitch = 0.15 * s     # a slight forward lean of the pelvis
            palms = {h: palm0[h] + s * (goal[h] - palm0[h]) for h in hands}
        q[:3] = base
        w, x, y, z = pitch_quat(pitch)
        q[3:7] = (x, y, z, w)
        q = ik.solve(q, feet, palms or None)
        for h in hands:
            targets[h][i] = palms[h]
        pp, qu, j = kin.unpack(q)
        root_pos.append(pp)
        root_quat.append(qu)
        joints.append(j)
    clip = from_root_and_joints(fps, np.array(root_pos), np.array(root_quat), np.array(joints), kin)
    return clip, SynthInfo(kind, float(fps), hold, targets, phases, squat)


def synth(kind: str = "squat", fps: float = 50.0, depth: float = 0.36, sit_back: float | None = None,
          hold_s: float = 1.0, kin: G1Kinematics | None = None, **kw) -> Clip:
    """The clip of `synth_with_info` (same arguments)."""
    return synth_with_info(kind, fps=fps, depth=depth, sit_back=sit_back, hold_s=hold_s, kin=kin, **kw)[0]
