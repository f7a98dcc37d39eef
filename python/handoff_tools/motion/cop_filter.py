"""Offline CoP-feasibility filter (paper appendix C.1) for canonical clips.

Per frame: static capture point xi = CoM_xy; support polygon S_delta = axis-aligned box of
the eight foot-contact corners (four per ankle-roll link) shrunk by delta per side; signed
distance h = min(xi_x - x_min, x_max - xi_x, xi_y - y_min, y_max - xi_y).

Deviations from the paper, and why:
* delta. The paper's 0.10 m per side assumes a bigger polygon. This G1's sole rectangle
  (the foot capsules, FACTS.md) is x in [-0.054, 0.132] in the ankle-roll frame, so the
  double-support box is ~0.186 m long: delta = 0.10 leaves an *empty* box in x (h < 0 for
  every pose). We keep the paper's intent (CoM well inside the feet, total inset
  delta + h_tgt) scaled to this foot: delta = 0.02 m and h_tgt = 0.02 m, i.e. the CoM must
  stay >= 4 cm from heel and toe edges (the central ~57 % of the foot length; the paper's
  0.14 m inset on its polygon is a similar fraction). Both are configurable.
* Box axes. The paper's box is world-aligned; a clip walking at a heading != 0 would get a
  loose box. `aabb_frame="feet"` (default) aligns the box with the mid-feet heading (equal
  to the world box at heading 0); `aabb_frame="world"` is the paper verbatim.
* Segments: a frame is a squat frame when root z < 0.65 m and root XY speed < 0.2 m/s;
  a 7-frame binary erosion removes isolated detections (the clip ends count as squat so a
  clip that starts squatting is not trimmed); runs shorter than 15 frames are dropped, so
  a clip without a 15-frame run is skipped entirely.
* Ramp: the correction of each segment's first/last frame is blended in linearly over the
  10 frames *outside* the segment, so every squat frame is fully corrected and the joint
  trajectory stays continuous.
* Joint limits: subspace joints are clamped to the MJCF limits inside the line search.

Correction: u* = max(0, h_tgt - h) / |a|^2 a, a = E^T J_cc,xy^T grad h, in the 7-D subspace
(bilateral hip pitch, ankle pitch, ankle roll, waist pitch); J_cc is the CoM Jacobian with the
floating base eliminated through the stacked feet constraint J_feet v = 0 (kinematics.py).
The step is iterated inside an Armijo backtracking search on the true (nonlinear, re-anchored)
violation; after each trial the floating base is re-anchored so the mid-feet pose is invariant.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.ndimage import binary_erosion

from handoff_tools.motion.clip import Clip, finish_clip
from handoff_tools.motion.kinematics import FrameKin, G1Kinematics, default_kinematics

_SIDE_GRADS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


@dataclass
class CopFilterConfig:
    delta: float = 0.02            # m, inward shrink per side of the support box
    h_tgt: float = 0.02            # m, target signed distance inside S_delta
    squat_height: float = 0.65     # m, root z below this ...
    squat_speed: float = 0.2       # m/s, ... and root XY speed below this
    erosion: int = 7               # frames
    min_segment: int = 15          # frames
    ramp: int = 10                 # frames
    aabb_frame: str = "feet"       # "feet" (mid-feet heading) or "world" (paper)
    max_iters: int = 30
    armijo_c: float = 1e-4
    backtrack: float = 0.5
    min_step: float = 1.0 / 256
    overshoot: float = 1e-5        # aim slightly past h_tgt so linearisation error lands inside
    clamp_limits: bool = True


def support_frame(kin: FrameKin, aabb_frame: str):
    """(origin_xy, R) with R's columns the box axes in world XY."""
    if aabb_frame == "world":
        return np.zeros(2), np.eye(2)
    if aabb_frame != "feet":
        raise ValueError(f"aabb_frame must be 'feet' or 'world', got {aabb_frame!r}")
    # Heading = yaw of the summed feet x-axes (the C++ filter uses the same definition).
    x = kin.feet_x[0][:2] + kin.feet_x[1][:2]
    yaw = np.arctan2(x[1], x[0])
    c, s = np.cos(yaw), np.sin(yaw)
    return kin.mid_feet.translation[:2].copy(), np.array([[c, -s], [s, c]])


def barrier(com_xy, corners_xy, origin, R, delta):
    """Signed distance h of com_xy to the delta-shrunk box of the corners, and dh/dcom_xy."""
    local = (np.asarray(corners_xy) - origin) @ R
    xi = (np.asarray(com_xy) - origin) @ R
    lo, hi = local.min(0) + delta, local.max(0) - delta
    d = np.array([xi[0] - lo[0], hi[0] - xi[0], xi[1] - lo[1], hi[1] - xi[1]])
    k = int(np.argmin(d))
    return float(d[k]), R @ _SIDE_GRADS[k]


class CopFilter:
    def __init__(self, config: CopFilterConfig | None = None, kin: G1Kinematics | None = None):
        self.cfg = config or CopFilterConfig()
        self.kin = kin or default_kinematics()

    # --- per configuration -----------------------------------------------------
    def h(self, q, jacobians=False, frame=None):
        K = self.kin.frame(q, jacobians)
        origin, R = frame if frame is not None else support_frame(K, self.cfg.aabb_frame)
        h, g = barrier(K.com[:2], K.corners[:, :2], origin, R, self.cfg.delta)
        return h, g, K

    def correction_direction(self, q):
        """(h, a, J_cc[:2] subspace cols) at q: a = E^T J_cc,xy^T grad h."""
        h, g, K = self.h(q, jacobians=True)
        Jcc = self.kin.contact_consistent_com_jacobian(K)[:2][:, self.kin.subspace]
        return h, Jcc.T @ g, Jcc

    def correct_frame(self, q):
        """Project one configuration onto h >= h_tgt. Returns (q_new, info)."""
        cfg, kin = self.cfg, self.kin
        K0 = kin.frame(q)
        mid0, frame = K0.mid_feet, support_frame(K0, cfg.aabb_frame)
        goal = cfg.h_tgt + cfg.overshoot
        q_cur = q.copy()
        h0 = h_cur = self.h(q, frame=frame)[0]
        iters = 0
        for iters in range(1, cfg.max_iters + 1):
            viol = goal - h_cur
            if viol <= 0:
                break
            _, g, K = self.h(q_cur, jacobians=True, frame=frame)
            Jcc = kin.contact_consistent_com_jacobian(K)[:2][:, kin.subspace]
            a = Jcc.T @ g
            if a @ a < 1e-12:
                break
            u = viol / (a @ a) * a
            alpha, accepted = 1.0, False
            joints = q_cur[kin.q_idx]
            while alpha >= cfg.min_step:
                j = joints.copy()
                j[kin.subspace] += alpha * u
                if cfg.clamp_limits:
                    lim = kin.pos_limits[kin.subspace]
                    j[kin.subspace] = np.clip(j[kin.subspace], lim[:, 0], lim[:, 1])
                q_try = q_cur.copy()
                q_try[kin.q_idx] = j
                q_try = kin.reanchor(q_try, mid0)
                h_try = self.h(q_try, frame=frame)[0]
                if max(goal - h_try, 0.0) <= viol * (1.0 - cfg.armijo_c * alpha):
                    q_cur, h_cur, accepted = q_try, h_try, True
                    break
                alpha *= cfg.backtrack
            if not accepted:
                break
        return q_cur, {"h_before": h0, "h_after": h_cur, "iters": iters}

    # --- per clip ----------------------------------------------------------------
    def clip_q(self, clip: Clip):
        return [self.kin.q_pin(clip.root_pos[t], clip.root_quat[t], clip.joint_pos[t]) for t in range(clip.num_frames)]

    def clip_h(self, clip: Clip) -> np.ndarray:
        return np.array([self.h(q)[0] for q in self.clip_q(clip)])

    def squat_segments(self, clip: Clip) -> list[tuple[int, int]]:
        cfg = self.cfg
        root = clip.root_pos
        speed = np.linalg.norm(np.gradient(root[:, :2], 1.0 / clip.fps, axis=0), axis=1) if clip.num_frames > 1 \
            else np.zeros(clip.num_frames)
        flags = (root[:, 2] < cfg.squat_height) & (speed < cfg.squat_speed)
        if cfg.erosion > 1:
            flags = binary_erosion(flags, structure=np.ones(cfg.erosion, bool), border_value=1)
        segments, t, T = [], 0, len(flags)
        while t < T:
            if flags[t]:
                s = t
                while t < T and flags[t]:
                    t += 1
                if t - s >= cfg.min_segment:
                    segments.append((s, t))
            else:
                t += 1
        return segments

    def filter_clip(self, clip: Clip):
        """Returns (filtered clip, report dict, per-frame h before, h after)."""
        cfg, kin = self.cfg, self.kin
        qs = self.clip_q(clip)
        T = clip.num_frames
        h_before = np.array([self.h(q)[0] for q in qs])
        segments = self.squat_segments(clip)
        new_q = {}
        delta = np.zeros((T, 29))
        corrected, failed = [], []
        for s, e in segments:
            for t in range(s, e):
                if h_before[t] >= cfg.h_tgt:
                    continue  # pass-through
                q_new, info = self.correct_frame(qs[t])
                new_q[t] = q_new
                delta[t] = q_new[kin.q_idx] - qs[t][kin.q_idx]
                corrected.append(t)
                if info["h_after"] < cfg.h_tgt - 1e-4:
                    failed.append(t)
        # Linear ramps outside each segment: weight 1 - k/(ramp+1) at k frames away.
        ramp_w = np.zeros(T)
        ramp_d = np.zeros((T, 29))
        in_seg = np.zeros(T, bool)
        for s, e in segments:
            in_seg[s:e] = True
        for s, e in segments:
            for boundary, sign in ((s, -1), (e - 1, 1)):
                if not np.any(delta[boundary]):
                    continue
                for k in range(1, cfg.ramp + 1):
                    t = boundary + sign * k
                    if t < 0 or t >= T or in_seg[t]:
                        break
                    w = 1.0 - k / (cfg.ramp + 1)
                    if w > ramp_w[t]:
                        ramp_w[t], ramp_d[t] = w, w * delta[boundary]
        ramped = [t for t in range(T) if ramp_w[t] > 0]
        for t in ramped:
            q = qs[t].copy()
            q[kin.q_idx] += ramp_d[t]
            new_q[t] = kin.reanchor(q, kin.frame(qs[t]).mid_feet)
        out = self._rebuild(clip, qs, new_q)
        h_after = h_before.copy()
        for t in new_q:
            h_after[t] = self.h(new_q[t])[0]
        squat_frames = [t for s, e in segments for t in range(s, e)]
        report = {
            "config": asdict(cfg),
            "delta": cfg.delta,
            "h_tgt": cfg.h_tgt,
            "fps": clip.fps,
            "num_frames": T,
            "squat_segments": [[int(s), int(e)] for s, e in segments],
            "frames_corrected": len(corrected),
            "corrected_frames": [int(t) for t in corrected],
            "frames_ramped": len(ramped),
            "frames_failed": [int(t) for t in failed],
            "min_h_before": float(h_before.min()) if T else None,
            "min_h_after": float(h_after.min()) if T else None,
            "min_h_squat_before": float(h_before[squat_frames].min()) if squat_frames else None,
            "min_h_squat_after": float(h_after[squat_frames].min()) if squat_frames else None,
            "skipped": not segments,
        }
        return out, report, h_before, h_after

    def _rebuild(self, clip: Clip, qs, new_q: dict) -> Clip:
        """Copy the clip, overwrite changed frames from FK, and re-difference velocities only
        on changed frames and their neighbours (everything else stays bit-identical)."""
        out = clip.copy()
        if not new_q:
            return out
        kin = self.kin
        for t, q in new_q.items():
            _, _, joints = kin.unpack(q)
            out.joint_pos[t] = joints
            out.body_pos_w[t], out.body_quat_w[t] = kin.body_states(q)
        fresh = finish_clip(clip.fps, out.joint_pos, out.body_pos_w, out.body_quat_w)
        touched = sorted({u for t in new_q for u in (t - 1, t, t + 1) if 0 <= u < clip.num_frames})
        for f in ("joint_vel", "body_lin_vel_w", "body_ang_vel_w"):
            getattr(out, f)[touched] = getattr(fresh, f)[touched]
        return out
