"""Motion data of the WBC task: canonical clips (handoff_tools.motion, mjlab npz), CoP-filtered,
synthetic squat / reach / squat_reach clips when no dataset is given, concatenated on the device."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from handoff_training.tasks.wbc.config import WbcTaskCfg


def _cache_dir() -> Path:
    return Path(os.environ.get("HANDOFF_CACHE", Path.home() / ".cache" / "handoff")) / "wbc_clips"


def load_clips(cfg: WbcTaskCfg):
    """Canonical clips, CoP-filtered per cfg; synthetic clips are generated once and cached."""
    from handoff_tools.motion.clip import load_npz, save_npz

    def cop(clip):
        if not cfg.cop_filter:
            return clip
        from handoff_tools.motion.cop_filter import CopFilter
        return CopFilter().filter_clip(clip)[0]

    if cfg.clips:
        paths = []
        for p in map(Path, cfg.clips):
            paths += sorted(p.glob("*.npz")) if p.is_dir() else [p]
        if not paths:
            raise FileNotFoundError(f"no npz clips in {cfg.clips}")
        return [cop(load_npz(p)) for p in paths]
    from handoff_tools.motion.synth import synth

    out = []
    for kind in cfg.synth_kinds:
        path = _cache_dir() / f"synth_{kind}{'_cop' if cfg.cop_filter else ''}.npz"
        if path.is_file():
            out.append(load_npz(path))
            continue
        clip = cop(synth(kind))
        save_npz(clip, path)
        out.append(clip)
    return out


class MotionLibrary:
    """All clips' frames concatenated on the device; (clip, frame) -> global frame index."""

    def __init__(self, clips, device: str) -> None:
        self.fps = float(clips[0].fps)
        if any(abs(c.fps - self.fps) > 1e-6 for c in clips):
            raise ValueError("all clips must share one fps")
        cat = lambda f: torch.tensor(np.concatenate([getattr(c, f) for c in clips]), dtype=torch.float32,
                                     device=device)
        self.joint_pos, self.joint_vel = cat("joint_pos"), cat("joint_vel")
        self.body_pos, self.body_quat = cat("body_pos_w"), cat("body_quat_w")
        self.body_lin_vel, self.body_ang_vel = cat("body_lin_vel_w"), cat("body_ang_vel_w")
        lengths = [c.num_frames for c in clips]
        self.length = torch.tensor(lengths, device=device)
        self.start = torch.tensor(np.concatenate([[0], np.cumsum(lengths)[:-1]]), device=device)
        self.num_clips = len(clips)
