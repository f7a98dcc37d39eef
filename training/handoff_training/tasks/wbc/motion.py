"""Motion data of the WBC task: canonical clips (handoff_tools.motion, mjlab npz), CoP-filtered,
synthetic squat / reach / squat_reach clips when no dataset is given, concatenated on the device."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from handoff_training.errors import TrainingError
from handoff_training.tasks.wbc.config import WbcTaskCfg


def _cache_dir() -> Path:
    return Path(os.environ.get("HANDOFF_CACHE", Path.home() / ".cache" / "handoff")) / "wbc_clips"


CLIP_FPS = 50.0
CLIP_SUFFIXES = (".npz", ".csv", ".pkl")


def clip_paths(specs) -> list[Path]:
    """Motion files from `--clips` entries: a clip file in any format handoff_tools.motion reads
    (mjlab / holosoma npz, LAFAN1 or BONES-SEED CSV, GMR pkl), a folder of them, or a manifest
    (.yaml / .txt: one path per line or a `clips:` list, relative to the manifest)."""
    out: list[Path] = []
    for spec in map(Path, specs):
        if spec.is_dir():
            found = sorted(p for p in spec.iterdir() if p.suffix in CLIP_SUFFIXES and p.is_file())
            if not found:
                raise TrainingError(f"--clips {spec}: no clip files ({', '.join(CLIP_SUFFIXES)}) in the folder")
            out += found
        elif spec.suffix in (".yaml", ".yml", ".txt"):
            out += _manifest(spec)
        elif spec.is_file():
            out.append(spec)
        else:
            raise TrainingError(f"--clips {spec}: no such file or folder")
    return out


def _manifest(path: Path) -> list[Path]:
    from handoff_tools.config_fields import load_yaml
    from handoff_tools.errors import ConfigError

    if not path.is_file():
        raise TrainingError(f"--clips {path}: no such manifest")
    if path.suffix == ".txt":
        entries = [ln.strip() for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    else:
        try:
            data = load_yaml(path)
        except ConfigError as exc:
            raise TrainingError(f"--clips {path}: {exc}") from exc
        entries = data.get("clips") if isinstance(data, dict) else data
        if not isinstance(entries, list) or not all(isinstance(e, str) for e in entries):
            raise TrainingError(f"--clips {path}: expected a list of clip paths (or `clips:` with one)")
    paths = [p if p.is_absolute() else path.parent / p for p in map(Path, entries)]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing or not paths:
        raise TrainingError(f"--clips {path}: " + (f"missing clips {missing}" if missing else "lists no clips"))
    return paths


def load_clips(cfg: WbcTaskCfg):
    """Canonical clips, CoP-filtered per cfg; synthetic clips are generated once and cached."""
    from handoff_tools.motion.clip import load_npz, save_npz

    def cop(clip):
        if not cfg.cop_filter:
            return clip
        from handoff_tools.motion.cop_filter import CopFilter
        return CopFilter().filter_clip(clip)[0]

    if cfg.clips:
        from handoff_tools.motion.clip import resample
        from handoff_tools.motion.formats import load

        paths = clip_paths(cfg.clips)
        # One frame rate for the library (the synthetic clips' 50 Hz, the policy rate).
        return [cop(resample(load(p), CLIP_FPS)) for p in paths]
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
