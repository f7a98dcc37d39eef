"""Keypoint retargeting of DeepMimic humanoid clips (pybullet_data) to the G1, per-frame IK.

Source: `pybullet_data/data/motions/humanoid3d_*.txt` (JSON `Frames`, each row: duration,
root pos 3, root quat 4, then local joint rotations chest 4, neck 4, right hip 4, right knee 1,
right ankle 4, right shoulder 4, right elbow 1, left hip 4, left knee 1, left ankle 4, left
shoulder 4, left elbow 1; quaternions wxyz; Y-up world, x forward, z to the right). The
skeleton's joint offsets are read from pybullet's `humanoid/humanoid.urdf` (which is the
DeepMimic humanoid at 4x scale; pybullet loads it with globalScaling 0.25).

Retarget (simple but real):
1. Humanoid FK -> keypoints: hip centre (root) + root orientation, ankles + ankle orientations,
   wrists, head centre (neck + 0.175 m).
2. Y-up -> Z-up: p' = C p, R' = C R C^T with C mapping (x, y, z) -> (x, -z, y).
3. Uniform scale s = G1 leg length / humanoid leg length (hip->knee->ankle), applied to every
   keypoint position (so a lying pose lies at a scaled height too).
4. Per-frame damped least-squares IK on the G1 (Pinocchio, floating base free): hip-centre
   position + pelvis orientation, ankle-roll frames' positions + orientations, wrist positions,
   a head point on the torso, plus a weak posture prior towards the default pose; warm-started
   from the previous frame; joints clamped to the MJCF limits after every step.
5. Floor: each frame is lifted (never lowered) so that no sole corner and no body origin
   (minus a 3 cm link-thickness allowance) is below z = 0.
The output is resampled to `fps` (keypoint positions linearly, orientations by slerp).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from handoff_tools.geometry import quat_to_matrix
from handoff_tools.motion.clip import Clip, from_root_and_joints
from handoff_tools.motion.kinematics import G1Kinematics, default_kinematics

C_YUP_TO_ZUP = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
SPHERICAL = ("chest", "neck", "right_hip", "right_knee", "right_ankle", "right_shoulder", "right_elbow",
             "left_hip", "left_knee", "left_ankle", "left_shoulder", "left_elbow")
REVOLUTE = ("right_knee", "right_elbow", "left_knee", "left_elbow")
PARENT = {"chest": "root", "neck": "chest", "right_hip": "root", "right_knee": "right_hip",
          "right_ankle": "right_knee", "right_shoulder": "chest", "right_elbow": "right_shoulder",
          "right_wrist": "right_elbow", "left_hip": "root", "left_knee": "left_hip", "left_ankle": "left_knee",
          "left_shoulder": "chest", "left_elbow": "left_shoulder", "left_wrist": "left_elbow"}
HEAD_ABOVE_NECK = 0.175   # m, the head sphere's centre (humanoid.urdf neck link visual origin / 4)
URDF_SCALE = 0.25


def pybullet_data_dir() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def deepmimic_clip_path(name: str) -> Path:
    return pybullet_data_dir() / "data" / "motions" / f"humanoid3d_{name}.txt"


def humanoid_offsets(urdf: Path | None = None) -> dict:
    """Joint name -> offset from the parent joint (m, humanoid Y-up frame), from pybullet's URDF."""
    urdf = urdf or pybullet_data_dir() / "humanoid" / "humanoid.urdf"
    text = Path(urdf).read_bytes().decode("latin-1")
    out = {}
    for m in re.finditer(r'<joint\s+name\s*=\s*"(\w+)".*?</joint>', text, re.S):
        name, body = m.group(1), m.group(0)
        o = re.search(r'<origin[^>]*xyz\s*=\s*"([^"]+)"', body)
        if o and name in PARENT:
            out[name] = np.array([float(v) for v in o.group(1).split()]) * URDF_SCALE
    missing = [j for j in PARENT if j not in out]
    if missing:
        raise ValueError(f"{urdf}: joints {missing} not found")
    return out


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def load_deepmimic(path) -> tuple[np.ndarray, np.ndarray]:
    """(frames [T, 44], times [T]) of a DeepMimic humanoid3d clip."""
    path = Path(path)
    d = json.loads(path.read_text())
    frames = np.asarray(d["Frames"], dtype=float)
    if frames.ndim != 2 or frames.shape[1] != 44:
        raise ValueError(f"{path}: field 'Frames' has shape {frames.shape}, expected [T, 44] (humanoid3d)")
    times = np.concatenate([[0.0], np.cumsum(frames[:-1, 0])])
    return frames, times


def humanoid_fk(frame, offsets) -> dict:
    """Keypoints of one frame in the humanoid's Y-up world: name -> (pos, R)."""
    rot, i = {}, 8
    for j in SPHERICAL:
        if j in REVOLUTE:
            rot[j] = _rz(frame[i])
            i += 1
        else:
            rot[j] = quat_to_matrix(frame[i:i + 4])
            i += 4
    world = {"root": (frame[1:4].copy(), quat_to_matrix(frame[4:8]))}
    for j in PARENT:  # parents come before children in PARENT's order
        p, R = world[PARENT[j]]
        world[j] = (p + R @ offsets[j], R @ rot.get(j, np.eye(3)))
    p, R = world["neck"]
    world["head"] = (p + R @ np.array([0.0, HEAD_ABOVE_NECK, 0.0]), R)
    return world


class G1Retargeter:
    """Damped least-squares keypoint IK on the G1 (Pinocchio)."""

    POINTS = {  # keypoint -> (G1 frame, weight position, weight orientation)
        "root": ("pelvis", 10.0, 3.0),
        "left_ankle": ("left_ankle_roll_link", 6.0, 1.0),
        "right_ankle": ("right_ankle_roll_link", 6.0, 1.0),
        "left_wrist": ("left_wrist_yaw_link", 3.0, 0.0),
        "right_wrist": ("right_wrist_yaw_link", 3.0, 0.0),
        "head": ("torso_link", 2.0, 0.0),
    }

    def __init__(self, kin: G1Kinematics | None = None, offsets: dict | None = None):
        import pinocchio as pin

        self.kin, self.pin = kin or default_kinematics(), pin
        m = self.kin.model
        self.offsets = offsets or humanoid_offsets()
        self.frames = {k: m.getFrameId(f) for k, (f, _, _) in self.POINTS.items()}
        q0 = self.kin.q_pin([0, 0, 0], [1, 0, 0, 0], np.zeros(29))
        d = self.kin.data
        pin.forwardKinematics(m, d, q0)
        pin.updateFramePlacements(m, d)
        P = {n: d.oMf[m.getFrameId(n)].translation.copy() for n in
             ("pelvis", "left_hip_pitch_link", "right_hip_pitch_link", "left_knee_link", "left_ankle_roll_link",
              "torso_link")}
        # Local offsets: the hip centre in the pelvis frame; the head centre on the torso
        # (12 cm above the torso origin's height ratio of the humanoid's neck-to-head).
        self.local = {k: np.zeros(3) for k in self.POINTS}
        self.local["root"] = 0.5 * (P["left_hip_pitch_link"] + P["right_hip_pitch_link"]) - P["pelvis"]
        g1_leg = (np.linalg.norm(P["left_knee_link"] - P["left_hip_pitch_link"])
                  + np.linalg.norm(P["left_ankle_roll_link"] - P["left_knee_link"]))
        hum_leg = np.linalg.norm(self.offsets["left_knee"]) + np.linalg.norm(self.offsets["left_ankle"])
        self.scale = g1_leg / hum_leg
        hum_head = (self.offsets["chest"] + self.offsets["neck"])[1] + HEAD_ABOVE_NECK
        self.local["head"] = np.array([0.0, 0.0, self.scale * hum_head - (P["torso_link"] - P["pelvis"] - self.local["root"])[2]])
        self.lo = m.lowerPositionLimit[7:].copy()
        self.hi = m.upperPositionLimit[7:].copy()
        self.q_default = self.kin.q_pin([0, 0, 0.76], [1, 0, 0, 0], self.kin.default_pose)

    def targets(self, world: dict) -> dict:
        """Humanoid keypoints -> G1 world targets (Z-up, scaled)."""
        C, s = C_YUP_TO_ZUP, self.scale
        out = {}
        for k in self.POINTS:
            p, R = world[k]
            out[k] = (s * (C @ p), C @ R @ C.T)
        return out

    def solve(self, q, targets, iters=12, damping=1e-3, posture=0.02):
        pin, m, d = self.pin, self.kin.model, self.kin.data
        q = q.copy()
        for _ in range(iters):
            pin.forwardKinematics(m, d, q)
            pin.updateFramePlacements(m, d)
            pin.computeJointJacobians(m, d, q)
            rows, errs = [], []
            for k, (_, wp, wr) in self.POINTS.items():
                f = self.frames[k]
                M = d.oMf[f]
                J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)
                off = M.rotation @ self.local[k]
                p = M.translation + off
                Jp = J[:3] - _skew(off) @ J[3:]
                pt, Rt = targets[k]
                rows.append(wp * Jp)
                errs.append(wp * (pt - p))
                if wr > 0:
                    rows.append(wr * J[3:])
                    errs.append(wr * pin.log3(Rt @ M.rotation.T))
            # Posture prior on the joints only.
            Jpost = np.zeros((29, m.nv))
            Jpost[np.arange(29), self.kin.v_idx] = posture
            rows.append(Jpost)
            errs.append(posture * (self.kin.default_pose - q[self.kin.q_idx]))
            A, b = np.vstack(rows), np.concatenate(errs)
            v = np.linalg.solve(A.T @ A + damping * np.eye(m.nv), A.T @ b)
            q = pin.integrate(m, q, v)
            q[7:] = np.clip(q[7:], self.lo, self.hi)
            if np.abs(v).max() < 1e-5:
                break
        return q

    def floor_lift(self, q, allowance=0.03):
        K = self.kin.frame(q)
        pos, _ = self.kin.body_states(q)
        low = min(K.corners[:, 2].min(), (pos[:, 2] - allowance).min())
        if low < 0:
            q = q.copy()
            q[2] -= low
        return q

    def errors(self, q, targets) -> dict:
        pin, m, d = self.pin, self.kin.model, self.kin.data
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        out = {}
        for k in self.POINTS:
            M = d.oMf[self.frames[k]]
            out[k] = float(np.linalg.norm(M.translation + M.rotation @ self.local[k] - targets[k][0]))
        return out


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0.0]])


def _resample(keys: list[dict], times: np.ndarray, fps: float, frames: slice | None):
    from scipy.spatial.transform import Rotation, Slerp

    t_out = np.arange(0.0, times[-1] + 1e-9, 1.0 / fps)
    if frames is not None:
        t_out = t_out[frames]
    out = [dict() for _ in t_out]
    for k in keys[0]:
        P = np.array([kp[k][0] for kp in keys])
        R = Rotation.from_matrix(np.array([kp[k][1] for kp in keys]))
        Pi = np.stack([np.interp(t_out, times, P[:, i]) for i in range(3)], 1)
        Ri = Slerp(times, R)(t_out).as_matrix()
        for i in range(len(t_out)):
            out[i][k] = (Pi[i], Ri[i])
    return out


def retarget_deepmimic(path, fps: float = 50.0, frames: slice | None = None, kin=None,
                       return_info: bool = False):
    """DeepMimic humanoid3d clip -> canonical G1 clip. `frames` selects output frames (tests)."""
    rt = G1Retargeter(kin)
    raw, times = load_deepmimic(path)
    keys = [rt.targets(humanoid_fk(f, rt.offsets)) for f in raw]
    keys = _resample(keys, times, fps, frames)
    q = rt.q_default.copy()
    # Start from the first frame's root pose so the warm start is close.
    pt, Rt = keys[0]["root"]
    q[:3] = pt - Rt @ rt.local["root"]
    q[3:7] = rt.pin.Quaternion(Rt).coeffs()
    root_pos, root_quat, joints, errs = [], [], [], []
    for i, tg in enumerate(keys):
        q = rt.solve(q, tg, iters=60 if i == 0 else 12)
        errs.append(rt.errors(q, tg))
        ql = rt.floor_lift(q)
        p, qu, j = rt.kin.unpack(ql)
        root_pos.append(p)
        root_quat.append(qu)
        joints.append(j)
    clip = from_root_and_joints(fps, np.array(root_pos), np.array(root_quat), np.array(joints), rt.kin)
    if not return_info:
        return clip
    e = {k: float(np.mean([x[k] for x in errs])) for k in errs[0]}
    info = {"source": str(path), "scale": rt.scale, "fps": fps, "num_frames": clip.num_frames,
            "mean_keypoint_error_m": e, "max_keypoint_error_m": float(max(max(x.values()) for x in errs))}
    return clip, info
