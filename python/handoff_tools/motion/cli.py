"""`handoff motion ...`: synth, filter, inspect for canonical (mjlab npz) clips.

  handoff motion synth squat|reach|squat_reach --out F.npz
  handoff motion filter IN.npz --out OUT.npz [--report R.json] [--plot P.png] [--delta D] [--h-tgt H]
  handoff motion inspect F.npz
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _plot(path, fps, root_z, h_before, h_after, cfg, segments):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.arange(len(root_z)) / fps
    fig, (a0, a1) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    a0.plot(t, h_before, label="h before")
    if h_after is not None:
        a0.plot(t, h_after, label="h after")
    a0.axhline(cfg.h_tgt, color="k", ls="--", lw=0.8, label="h_tgt")
    a0.axhline(0.0, color="r", ls=":", lw=0.8)
    a0.set_ylabel("CoM margin h (m)")
    a0.legend(loc="lower right")
    a1.plot(t, root_z)
    a1.axhline(cfg.squat_height, color="k", ls="--", lw=0.8)
    a1.set_ylabel("root height (m)")
    a1.set_xlabel("time (s)")
    for s, e in segments:
        for ax in (a0, a1):
            ax.axvspan(s / fps, e / fps, color="orange", alpha=0.15)
    fig.suptitle(f"CoP filter: delta {cfg.delta:g} m, h_tgt {cfg.h_tgt:g} m")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _config(args):
    from handoff_tools.motion.cop_filter import CopFilterConfig

    cfg = CopFilterConfig()
    if getattr(args, "delta", None) is not None:
        cfg.delta = args.delta
    if getattr(args, "h_tgt", None) is not None:
        cfg.h_tgt = args.h_tgt
    if getattr(args, "aabb_frame", None):
        cfg.aabb_frame = args.aabb_frame
    return cfg


def cmd_synth(args) -> int:
    from handoff_tools.motion.clip import save_npz
    from handoff_tools.motion.synth import synth

    clip = synth(args.kind, fps=args.fps)
    save_npz(clip, args.out)
    print(f"wrote {args.out}: {args.kind}, {clip.num_frames} frames at {clip.fps:g} fps")
    return 0


def cmd_filter(args) -> int:
    from handoff_tools.motion.clip import ClipError, load_npz, save_npz
    from handoff_tools.motion.cop_filter import CopFilter

    try:
        clip = load_npz(args.input)
    except ClipError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    filt = CopFilter(_config(args))
    out, report, hb, ha = filt.filter_clip(clip)
    report["input"], report["output"] = str(args.input), str(args.out)
    save_npz(out, args.out)
    text = json.dumps(report, indent=2)
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
        Path(args.report).write_text(text + "\n")
    if args.plot:
        _plot(args.plot, clip.fps, clip.root_pos[:, 2], hb, ha, filt.cfg, report["squat_segments"])
    print(f"{args.input} -> {args.out}: segments {report['squat_segments']}, {report['frames_corrected']} corrected, "
          f"{report['frames_ramped']} ramped, min h {report['min_h_before']:.4f} -> {report['min_h_after']:.4f} m "
          f"(delta {report['delta']:g}, h_tgt {report['h_tgt']:g})")
    return 0 if not report["frames_failed"] else 1


def cmd_inspect(args) -> int:
    from handoff_tools.motion.clip import ClipError, load_npz
    from handoff_tools.motion.cop_filter import CopFilter

    try:
        clip = load_npz(args.input)
    except ClipError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    filt = CopFilter(_config(args))
    h = filt.clip_h(clip)
    z = clip.root_pos[:, 2]
    print(f"{args.input}\n  fps {clip.fps:g}, {clip.num_frames} frames, {clip.num_frames / clip.fps:.2f} s\n"
          f"  root z [{z.min():.3f}, {z.max():.3f}] m\n"
          f"  CoM margin h [{h.min():.4f}, {h.max():.4f}] m (delta {filt.cfg.delta:g}); "
          f"{int((h < filt.cfg.h_tgt).sum())} frames below h_tgt {filt.cfg.h_tgt:g}\n"
          f"  squat segments {filt.squat_segments(clip)}")
    if args.plot:
        _plot(args.plot, clip.fps, z, h, None, filt.cfg, filt.squat_segments(clip))
    return 0


def add_motion_parser(subparsers) -> argparse.ArgumentParser:
    motion = subparsers.add_parser("motion", help="motion clips: synth, filter, inspect")
    sub = motion.add_subparsers(dest="motion_command", required=True)

    def common(p):
        p.add_argument("--delta", type=float, default=None, help="support-box margin per side (m)")
        p.add_argument("--h-tgt", dest="h_tgt", type=float, default=None, help="target margin (m)")
        p.add_argument("--aabb-frame", choices=("feet", "world"), default=None)
        p.add_argument("--plot", default=None, help="PNG of h and root height over time")

    s = sub.add_parser("synth", help="procedural clip (IK, feet planted)")
    s.add_argument("kind", choices=("squat", "reach", "squat_reach"))
    s.add_argument("--out", required=True)
    s.add_argument("--fps", type=float, default=50.0)
    s.set_defaults(motion_func=cmd_synth)

    f = sub.add_parser("filter", help="CoP-feasibility filter (appendix C.1)")
    f.add_argument("input", metavar="IN")
    f.add_argument("--out", required=True)
    f.add_argument("--report", default=None)
    common(f)
    f.set_defaults(motion_func=cmd_filter)

    i = sub.add_parser("inspect", help="summary of a clip")
    i.add_argument("input", metavar="FILE")
    common(i)
    i.set_defaults(motion_func=cmd_inspect)
    return motion


def run(args) -> int:
    return args.motion_func(args)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="handoff")
    add_motion_parser(parser.add_subparsers(dest="subcommand", required=True))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
