"""The canonical clip: mjlab/BeyondMimic npz, body states from forward kinematics.

Fields (FACTS.md): fps, joint_pos [T,29], joint_vel [T,29], body_pos_w [T,30,3],
body_quat_w [T,30,4] wxyz, body_lin_vel_w [T,30,3], body_ang_vel_w [T,30,3]; world frame,
mjlab body order (body 0 = pelvis = root), joints in motor order. Every load error names
the file and the field.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from handoff_tools.errors import HandoffError

NUM_JOINTS = 29
NUM_BODIES = 30
FIELDS = ("joint_pos", "joint_vel", "body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w")


class ClipError(HandoffError, ValueError):
    """A bad motion file; the message names the file and the field."""


@dataclass
class Clip:
    fps: float
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    body_pos_w: np.ndarray
    body_quat_w: np.ndarray
    body_lin_vel_w: np.ndarray
    body_ang_vel_w: np.ndarray

    @property
    def num_frames(self) -> int:
        return self.joint_pos.shape[0]

    @property
    def root_pos(self) -> np.ndarray:
        return self.body_pos_w[:, 0]

    @property
    def root_quat(self) -> np.ndarray:
        return self.body_quat_w[:, 0]

    def copy(self) -> "Clip":
        return replace(self, **{f: getattr(self, f).copy() for f in FIELDS})


def quat_angvel_wxyz(quat: np.ndarray, fps: float) -> np.ndarray:
    """World angular velocity from a [T, ..., 4] wxyz quaternion track (central differences):
    omega = 2 * vec(dq/dt * conj(q))."""
    q = quat.copy()
    # Sign continuity so differences are small.
    for t in range(1, q.shape[0]):
        flip = (q[t] * q[t - 1]).sum(-1) < 0
        q[t][flip] *= -1
    dq = np.gradient(q, 1.0 / fps, axis=0)
    w, x, y, z = (q[..., i] for i in range(4))
    dw, dx, dy, dz = (dq[..., i] for i in range(4))
    # vec(dq * conj(q)) for the Hamilton product.
    ox = -dw * x + dx * w - dy * z + dz * y
    oy = -dw * y + dx * z + dy * w - dz * x
    oz = -dw * z - dx * y + dy * x + dz * w
    return 2.0 * np.stack([ox, oy, oz], -1)


def from_root_and_joints(fps: float, root_pos, root_quat_wxyz, joint_pos, kin=None) -> Clip:
    """Build a canonical clip: body poses by forward kinematics, velocities by differences."""
    from handoff_tools.motion.kinematics import default_kinematics

    kin = kin or default_kinematics()
    root_pos, root_quat_wxyz, joint_pos = (np.asarray(a, dtype=float) for a in (root_pos, root_quat_wxyz, joint_pos))
    T = joint_pos.shape[0]
    body_pos = np.empty((T, NUM_BODIES, 3))
    body_quat = np.empty((T, NUM_BODIES, 4))
    for t in range(T):
        body_pos[t], body_quat[t] = kin.body_states(kin.q_pin(root_pos[t], root_quat_wxyz[t], joint_pos[t]))
    return finish_clip(fps, joint_pos, body_pos, body_quat)


def resample(clip: Clip, fps: float, kin=None) -> Clip:
    """The clip at another frame rate: root position and joints interpolated linearly, the root
    orientation by slerp, bodies recomputed by forward kinematics (so they stay consistent)."""
    fps = float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise ClipError(f"resample: expected a positive frame rate, got {fps}")
    if abs(fps - clip.fps) < 1e-9 or clip.num_frames < 2:
        return clip
    duration = (clip.num_frames - 1) / clip.fps
    t_new = np.arange(int(np.floor(duration * fps + 1e-9)) + 1) / fps
    t_old = np.arange(clip.num_frames) / clip.fps
    i = np.clip(np.searchsorted(t_old, t_new, side="right") - 1, 0, clip.num_frames - 2)
    w = ((t_new - t_old[i]) * clip.fps)[:, None]
    lerp = lambda a: a[i] * (1.0 - w) + a[i + 1] * w  # noqa: E731
    q0, q1 = clip.root_quat[i], clip.root_quat[i + 1].copy()
    q1[np.sum(q0 * q1, axis=1) < 0] *= -1.0            # the short way round
    dot = np.clip(np.sum(q0 * q1, axis=1, keepdims=True), -1.0, 1.0)
    theta = np.arccos(dot)
    small = theta[:, 0] < 1e-6
    sin = np.where(small[:, None], 1.0, np.sin(theta))
    a = np.where(small[:, None], 1.0 - w, np.sin((1.0 - w) * theta) / sin)
    b = np.where(small[:, None], w, np.sin(w * theta) / sin)
    quat = a * q0 + b * q1
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return from_root_and_joints(fps, lerp(clip.root_pos), quat, lerp(clip.joint_pos), kin)


def finish_clip(fps, joint_pos, body_pos, body_quat) -> Clip:
    dt = 1.0 / fps
    if joint_pos.shape[0] < 2:
        zeros = np.zeros_like(joint_pos), np.zeros_like(body_pos), np.zeros_like(body_pos)
        return Clip(float(fps), joint_pos, zeros[0], body_pos, body_quat, zeros[1], zeros[2])
    return Clip(float(fps), joint_pos, np.gradient(joint_pos, dt, axis=0), body_pos, body_quat,
                np.gradient(body_pos, dt, axis=0), quat_angvel_wxyz(body_quat, fps))


def validate(clip: Clip, where: str = "<clip>") -> Clip:
    if not np.isfinite(clip.fps) or clip.fps <= 0:
        raise ClipError(f"{where}: field 'fps' must be a positive number, got {clip.fps!r}")
    T = clip.joint_pos.shape[0] if clip.joint_pos.ndim == 2 else -1
    shapes = {"joint_pos": (T, NUM_JOINTS), "joint_vel": (T, NUM_JOINTS), "body_pos_w": (T, NUM_BODIES, 3),
              "body_quat_w": (T, NUM_BODIES, 4), "body_lin_vel_w": (T, NUM_BODIES, 3),
              "body_ang_vel_w": (T, NUM_BODIES, 3)}
    for name, shape in shapes.items():
        a = getattr(clip, name)
        if a.ndim != len(shape) or a.shape[1:] != shape[1:] or (T >= 0 and a.shape[0] != T):
            hint = f" (expected {NUM_JOINTS} joints)" if name.startswith("joint") and a.ndim == 2 else ""
            raise ClipError(f"{where}: field '{name}' has shape {a.shape}, expected [T, "
                            f"{', '.join(map(str, shape[1:]))}]{hint}")
        if not np.all(np.isfinite(a)):
            t = int(np.argwhere(~np.isfinite(a))[0][0])
            raise ClipError(f"{where}: field '{name}' has NaN/inf (first at frame {t})")
    if T < 1:
        raise ClipError(f"{where}: field 'joint_pos' has no frames")
    norms = np.linalg.norm(clip.body_quat_w, axis=-1)
    if np.abs(norms - 1).max() > 1e-3:
        raise ClipError(f"{where}: field 'body_quat_w' is not unit quaternions (|q| up to {norms.max():.4g})")
    return clip


def load_npz(path) -> Clip:
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - report which file, whatever numpy says
        raise ClipError(f"{path}: not a readable npz ({exc})") from exc
    with data:
        missing = [f for f in ("fps",) + FIELDS if f not in data.files]
        if missing:
            raise ClipError(f"{path}: missing field '{missing[0]}' (mjlab npz needs fps, {', '.join(FIELDS)})")
        fps_arr = np.asarray(data["fps"])
        if fps_arr.size != 1 or not np.issubdtype(fps_arr.dtype, np.number):
            raise ClipError(f"{path}: field 'fps' must be one number, got {fps_arr.dtype} {fps_arr.shape}")
        arrays = {f: np.asarray(data[f], dtype=float) for f in FIELDS}
    return validate(Clip(float(fps_arr.reshape(())), **arrays), str(path))


def save_npz(clip: Clip, path) -> Path:
    path = Path(path)
    validate(clip, str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    # float64 so a load/save round trip is bit-exact (the filter's pass-through promise).
    np.savez(path, fps=np.array([clip.fps]), **{f: np.asarray(getattr(clip, f), dtype=float) for f in FIELDS})
    return path
