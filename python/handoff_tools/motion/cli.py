"""`handoff motion ...`: convert, inspect, synth, retarget, filter, render, manifest.

  handoff motion convert IN --out OUT.npz [--from FMT] [--to FMT] [--fps F] [--quat-order xyzw|wxyz]
  handoff motion synth squat|reach|reach2|squat-reach|squat-reach2|bimanual-hold --out F.npz
  handoff motion retarget getup_faceup|getup_facedown|PATH.txt --out F.npz [--fps 50] [--info J.json]
  handoff motion filter IN --out OUT.npz [--report R.json] [--plot P.png] [--delta D] [--h-tgt H]
  handoff motion inspect IN
  handoff motion render IN --out-dir DIR [--frames N] [--after FILTERED.npz]
  handoff motion manifest [--out config/motion/manifest.yaml]

IN is any supported file (formats.py: mjlab/holosoma npz, LAFAN1 CSV, BONES-SEED CSV, GMR pkl;
auto-detected) or `source:<id>` from an installed package (sources.py, e.g. source:holosoma/box_lift).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _plot(path, fps, root_z, h_before, h_after, cfg, segments) -> Path:
    from handoff_tools.motion.render import plot_clip

    return plot_clip(path, fps, root_z, h_before, h_after, cfg.h_tgt, cfg.squat_height, segments,
                     title=f"CoP filter: delta {cfg.delta:g} m, h_tgt {cfg.h_tgt:g} m")


def _wrote(*paths) -> None:
    for path in paths:
        print(f"wrote {path}")


def _write_json(path, data: dict) -> Path:
    """A report JSON led by its provenance block (version, commit, date, command)."""
    from handoff_tools.provenance import provenance

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"provenance": provenance(), **data}, indent=2) + "\n")
    return path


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
    import numpy as np

    from handoff_tools.motion.clip import save_npz
    from handoff_tools.motion.synth import LegIK, synth_with_info

    kind = args.kind
    if getattr(args, "hands", None) == 2 and kind in ("squat-reach", "squat_reach"):
        kind = "squat-reach2"
    kw = {k: getattr(args, k) for k in ("duration", "depth", "sit_back", "target", "side", "width")
          if getattr(args, k, None) is not None}
    try:
        clip, info = synth_with_info(kind, fps=args.fps, **kw)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    save_npz(clip, args.out)
    msg = f"wrote {args.out}: {info.kind}, {clip.num_frames} frames at {clip.fps:g} fps"
    if info.palm_targets:
        from handoff_tools.motion.kinematics import default_kinematics

        kin = default_kinematics()
        ik = LegIK(kin)
        err = 0.0
        for i in range(*info.hold):
            P = ik.palm_positions(kin.q_pin(clip.root_pos[i], clip.root_quat[i], clip.joint_pos[i]))
            err = max(err, *(float(np.linalg.norm(P[h] - tg[i])) for h, tg in info.palm_targets.items()))
        msg += f"; hold frames {info.hold[0]}-{info.hold[1] - 1}, max palm error {err * 1000:.1f} mm"
        if err > 0.02:
            msg += " (target out of reach: best effort)"
    print(msg)
    return 0


def _load(args):
    from handoff_tools.motion.sources import load_any

    kw = {}
    for k in ("fmt", "fps", "quat_order"):
        if getattr(args, k, None) is not None:
            kw[k] = getattr(args, k)
    return load_any(args.input, **kw)


def _load_or_say_why(args):
    """The input clip, or None after printing why it cannot be read."""
    from handoff_tools.motion.clip import ClipError
    try:
        return _load(args)
    except ClipError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None


def cmd_filter(args) -> int:
    from handoff_tools.motion.clip import save_npz
    from handoff_tools.motion.cop_filter import CopFilter

    clip = _load_or_say_why(args)
    if clip is None:
        return 2
    filt = CopFilter(_config(args))
    out, report, hb, ha = filt.filter_clip(clip)
    report["input"], report["output"] = str(args.input), str(args.out)
    save_npz(out, args.out)
    _wrote(args.out)
    if args.report:
        _wrote(_write_json(args.report, report))
    if args.plot:
        _wrote(_plot(args.plot, clip.fps, clip.root_pos[:, 2], hb, ha, filt.cfg, report["squat_segments"]))
    print(f"{args.input} -> {args.out}: segments {report['squat_segments']}, {report['frames_corrected']} corrected, "
          f"{report['frames_ramped']} ramped, min h {report['min_h_before']:.4f} -> {report['min_h_after']:.4f} m "
          f"(delta {report['delta']:g}, h_tgt {report['h_tgt']:g})")
    return 0 if not report["frames_failed"] else 1


def cmd_inspect(args) -> int:
    from handoff_tools.motion.cop_filter import CopFilter

    clip = _load_or_say_why(args)
    if clip is None:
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
        _wrote(_plot(args.plot, clip.fps, z, h, None, filt.cfg, filt.squat_segments(clip)))
    return 0


def cmd_convert(args) -> int:
    from handoff_tools.motion import formats
    from handoff_tools.motion.clip import ClipError

    try:
        clip = _load(args)
        formats.save(clip, args.out, args.to)
    except ClipError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}: {args.input} as {args.to}, {clip.num_frames} frames at {clip.fps:g} fps, "
          f"{clip.num_frames / clip.fps:.2f} s")
    return 0


def cmd_retarget(args) -> int:
    from handoff_tools.motion.clip import save_npz
    from handoff_tools.motion.retarget import deepmimic_clip_path, retarget_deepmimic

    src = Path(args.source) if Path(args.source).is_file() else deepmimic_clip_path(args.source)
    if not src.is_file():
        print(f"error: {args.source}: neither a file nor a DeepMimic clip in pybullet_data ({src})", file=sys.stderr)
        return 2
    clip, info = retarget_deepmimic(src, fps=args.fps, return_info=True)
    save_npz(clip, args.out)
    if args.info:
        _wrote(_write_json(args.info, info))
    print(f"wrote {args.out}: {src.name} retargeted, {clip.num_frames} frames at {clip.fps:g} fps, scale {info['scale']:.3f}, "
          f"mean keypoint error {json.dumps({k: round(v, 3) for k, v in info['mean_keypoint_error_m'].items()})}")
    return 0


def cmd_render(args) -> int:
    from handoff_tools.motion import formats
    from handoff_tools.motion.clip import ClipError
    from handoff_tools.motion.cop_filter import CopFilter
    from handoff_tools.motion.render import plot_clip, render_frames

    try:
        clip = _load(args)
        after = formats.load(args.after) if args.after else None
    except ClipError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out_dir)
    filt = CopFilter(_config(args))
    frames = render_frames(after or clip, out, count=args.frames, width=args.width, height=args.height)
    hb = filt.clip_h(clip)
    ha = filt.clip_h(after) if after is not None else None
    plot = plot_clip(out / "timeline.png", clip.fps, clip.root_pos[:, 2], hb, ha, filt.cfg.h_tgt,
                     filt.cfg.squat_height, filt.squat_segments(clip), title=f"{args.input}  (delta {filt.cfg.delta:g} m)")
    _wrote(*frames, plot)
    return 0


def cmd_manifest(args) -> int:
    from handoff_tools.motion.sources import manifest, write_manifest

    path = write_manifest(args.out)
    print(f"wrote {path}: {len(manifest())} sources")
    return 0


def add_motion_parser(subparsers) -> argparse.ArgumentParser:
    motion = subparsers.add_parser("motion", help="motion clips: convert, inspect, synth, retarget, filter, "
                                                  "render, manifest")
    sub = motion.add_subparsers(dest="motion_command", required=True)

    from handoff_tools.motion.cop_filter import CopFilterConfig

    cop = CopFilterConfig()

    def margins(p):
        p.add_argument("--delta", type=float, default=cop.delta, help="support-box shrink per side (m)")
        p.add_argument("--h-tgt", dest="h_tgt", type=float, default=cop.h_tgt,
                       help="target CoM margin inside the shrunk box (m)")

    def common(p):
        margins(p)
        p.add_argument("--aabb-frame", choices=("feet", "world"), default=cop.aabb_frame,
                       help="support box axes: feet = the mid-feet heading, world = the paper's world axes")
        p.add_argument("--plot", default=None, metavar="PNG", help="write a plot of h and root height over time")

    from handoff_tools.motion.synth import ALIASES, KINDS

    s = sub.add_parser("synth", help="procedural clip (IK, feet planted, minimum-jerk timing)")
    s.add_argument("kind", choices=KINDS + tuple(ALIASES), metavar="KIND",
                   help="one of " + ", ".join(KINDS))
    s.add_argument("--out", required=True, metavar="OUT.npz", help="the clip to write (mjlab npz)")
    s.add_argument("--fps", type=float, default=50.0, help="frame rate (Hz)")
    s.add_argument("--duration", type=float, default=None, help="total seconds (sets the hold phase)")
    s.add_argument("--depth", type=float, default=None, help="squat kinds: pelvis drop (m, default 0.36)")
    s.add_argument("--sit-back", dest="sit_back", type=float, default=None,
                   help="squat kinds: pelvis shift behind the stance (m)")
    s.add_argument("--target", type=float, nargs=3, metavar=("X", "Y", "Z"), default=None,
                   help="reach kinds: palm offset from rest (forward, toward the midline, up; m); "
                        "bimanual-hold: box centre (m, soles at z = 0)")
    s.add_argument("--side", choices=("left", "right"), default=None, help="one-handed kinds: which hand")
    s.add_argument("--hands", type=int, choices=(1, 2), default=None, help="squat-reach: 2 = squat-reach2")
    s.add_argument("--width", type=float, default=None, help="bimanual-hold: palm distance (m, default 0.30)")
    s.set_defaults(motion_func=cmd_synth)

    def source(p):
        from handoff_tools.motion.formats import FORMATS

        p.add_argument("input", metavar="IN", help="a motion file (any supported format) or source:<id>")
        p.add_argument("--from", dest="fmt", choices=FORMATS, default=None, help="input format (default: detect)")
        p.add_argument("--fps", type=float, default=None, help="frame rate for CSV inputs (default 30 / 120)")
        p.add_argument("--quat-order", dest="quat_order", choices=("xyzw", "wxyz"), default=None,
                       help="GMR pkl root_rot order (default: detect from standing frames)")

    from handoff_tools.motion.formats import FORMATS

    c = sub.add_parser("convert", help="any supported format -> canonical mjlab npz (or --to another)")
    source(c)
    c.add_argument("--out", required=True, metavar="OUT", help="the converted clip to write")
    c.add_argument("--to", choices=FORMATS, default="mjlab", help="output format")
    c.set_defaults(motion_func=cmd_convert)

    r = sub.add_parser("retarget", help="DeepMimic humanoid clip (pybullet_data) -> G1 by keypoint IK")
    r.add_argument("source", help="getup_faceup, getup_facedown, ... or a humanoid3d_*.txt path")
    r.add_argument("--out", required=True, metavar="OUT.npz", help="the G1 clip to write (mjlab npz)")
    r.add_argument("--fps", type=float, default=50.0, help="output frame rate (Hz)")
    r.add_argument("--info", default=None, help="JSON with scale and keypoint errors")
    r.set_defaults(motion_func=cmd_retarget)

    d = sub.add_parser("render", help="PNG frames (MuJoCo offscreen) and a root-height / CoM-margin plot")
    source(d)
    d.add_argument("--out-dir", dest="out_dir", required=True, metavar="DIR",
                   help="where the frames and timeline.png go")
    d.add_argument("--frames", type=int, default=4, help="frames to render, evenly spaced over the clip")
    d.add_argument("--width", type=int, default=320, help="frame width (px)")
    d.add_argument("--height", type=int, default=240, help="frame height (px)")
    d.add_argument("--after", default=None, help="the filtered clip: plot h before/after, render it")
    margins(d)
    d.set_defaults(motion_func=cmd_render)

    mf = sub.add_parser("manifest", help="write the dataset manifest of installed motion sources")
    mf.add_argument("--out", default=str(Path(__file__).resolve().parents[3] / "config" / "motion" / "manifest.yaml"),
                    help="manifest YAML to write")
    mf.set_defaults(motion_func=cmd_manifest)

    f = sub.add_parser("filter", help="CoP-feasibility filter (appendix C.1)")
    source(f)
    f.add_argument("--out", required=True, metavar="OUT.npz", help="the filtered clip to write")
    f.add_argument("--report", default=None, metavar="JSON", help="also write the filter report JSON here")
    common(f)
    f.set_defaults(motion_func=cmd_filter)

    i = sub.add_parser("inspect", help="summary of a clip")
    source(i)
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
