"""Procedural G1 clips (feet planted, minimum-jerk timing, Pinocchio IK) for tests and early
WBC-teacher data.

The pelvis follows a scripted pose; each leg's 6 joints are solved by damped Gauss-Newton on
its foot pose (planted at the initial stance), the arms by position IK of a palm target where a
reach is asked for. `squat` deliberately sits back (pelvis behind the ankles, torso upright)
so its bottom violates the CoP margin - the filter's test case.
"""

from __future__ import annotations

import numpy as np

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


def min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def profile(t, t_down, t_hold, t_up, t_pad):
    """0 -> 1 -> 0 with minimum-jerk transitions and padding before/after."""
    a = min_jerk((t - t_pad) / t_down)
    b = min_jerk((t - t_pad - t_down - t_hold) / t_up)
    return a - b


def pitch_quat(angle):
    return np.array([np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0])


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

    def solve(self, q, feet_targets, palm_targets=None, iters=50, tol=1e-9, damping=1e-6):
        """Joints of q (base held) so the ankle-roll frames reach feet_targets (pin.SE3 pair)
        and palms (dict side -> world xyz) their targets."""
        pin, m, d, kin = self.pin, self.kin.model, self.kin.data, self.kin
        q = q.copy()
        palm_targets = palm_targets or {}
        for _ in range(iters):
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
            for side, target in palm_targets.items():
                f = self.palm[side]
                err = np.asarray(target) - d.oMf[f].translation
                J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)[:3, self.arm_cols[side]]
                v[self.arm_cols[side]] = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), err)
                worst = max(worst, np.abs(err).max() * 1e-2)  # arms: best effort
            q = pin.integrate(m, q, v)
            q[7:] = np.clip(q[7:], self.lo[7:], self.hi[7:])
            if worst < tol:
                break
        return q


def _stance(kin: G1Kinematics):
    """Default pose with the soles on z = 0; returns (q, feet SE3 pair)."""
    q = kin.q_pin([0, 0, 0.76], [1, 0, 0, 0], kin.default_pose)
    K = kin.frame(q)
    q[2] -= K.corners[:, 2].min()
    K = kin.frame(q)
    return q, [kin.data.oMf[f].copy() for f in kin.foot_frames]


def synth(kind: str = "squat", fps: float = 50.0, depth: float = 0.36, sit_back: float = 0.13,
          hold_s: float = 1.0, kin: G1Kinematics | None = None) -> Clip:
    """kind: squat | reach | squat_reach. depth: pelvis drop (m); sit_back: pelvis shift
    behind the stance (m) at the bottom."""
    kin = kin or default_kinematics()
    ik = LegIK(kin)
    q0, feet = _stance(kin)
    t_pad, t_down, t_up = 0.4, 1.4, 1.4
    T = int(round((2 * t_pad + t_down + hold_s + t_up) * fps))
    ts = np.arange(T) / fps
    squat = kind in ("squat", "squat_reach")
    reach = kind in ("reach", "squat_reach")
    if kind not in ("squat", "reach", "squat_reach"):
        raise ValueError(f"unknown synth kind {kind!r} (squat, reach, squat_reach)")
    K0 = kin.frame(q0)
    palm0 = kin.data.oMf[ik.palm["right"]].translation.copy()
    root_pos, root_quat, joints = [], [], []
    q = q0.copy()
    for t in ts:
        s = profile(t, t_down, hold_s, t_up, t_pad)
        base = q0[:3].copy()
        pitch = 0.0
        if squat:
            base[2] -= depth * s
            base[0] -= sit_back * s
            pitch = 0.15 * s     # a slight forward lean of the pelvis
        q[:3] = base
        w, x, y, z = pitch_quat(pitch)
        q[3:7] = (x, y, z, w)
        palms = None
        if reach:
            # One-handed forward-low reach with the right palm.
            target = palm0 + s * np.array([0.25, 0.05, -0.15 - (depth if squat else 0.0) * 0.5])
            palms = {"right": target}
        q = ik.solve(q, feet, palms)
        p, qu, j = kin.unpack(q)
        root_pos.append(p)
        root_quat.append(qu)
        joints.append(j)
    del K0
    return from_root_and_joints(fps, np.array(root_pos), np.array(root_quat), np.array(joints), kin)
