"""`handoff eval report DIR...`: the paper's table (|Δvx| |Δvy| |Δωz| Feas. Robust WS), one
row per result directory (velocity.json and/or workspace.json), Markdown + HTML, with the
directories' plots."""

from __future__ import annotations

import html
import json
import os
from pathlib import Path


def _load(d: Path, name: str) -> dict | None:
    p = d / name
    return json.loads(p.read_text()) if p.is_file() else None


def collect(dirs) -> list[dict]:
    rows = []
    for d in map(Path, dirs):
        v, w = _load(d, "velocity.json"), _load(d, "workspace.json")
        if v is None and w is None:
            raise FileNotFoundError(f"{d}: no velocity.json or workspace.json")
        src = v or w
        policy = str(src["policy"])
        if policy.endswith((".onnx", ".yaml", ".yml")):   # a contract path: its file name reads better
            policy = Path(policy).stem
        name = policy + (" + IK" if str(src.get("adapter", "")).startswith("ik") else "")
        if w is not None and not w.get("complete", True):
            name += f" (PARTIAL: {w['trials']}/{w['trials_expected']} trials)"
        rows.append({"name": name, "dir": d, "velocity": v, "workspace": w,
                     "plots": [p for p in (d / "velocity.png", d / "workspace_hull.png") if p.is_file()]})
    return rows


def _cells(r: dict) -> list[str]:
    v, w = r["velocity"], r["workspace"]
    out = [f"{v['mae'][a]:.2f}" if v else "–" for a in ("vx", "vy", "wz")]
    out.append(f"{100 * w['feasible_frac']:.1f}" if w else "–")
    out.append(_volume(w["robust_ws_m3"]) if w else "–")
    return out


def _volume(v: float) -> str:
    # The paper prints two decimals; a near-zero baseline would read "0.00".
    return f"{v:.2f}" if v >= 0.01 or v == 0.0 else f"{v:.4f}"


def _md(cell: str) -> str:
    return cell.replace("|", "\\|")   # |Δvx| inside a Markdown table cell


HEADER = ["Method", "|Δvx|", "|Δvy|", "|Δωz|", "Feas.", "Robust WS"]
UNITS = ["", "(m/s) ↓", "(m/s) ↓", "(rad/s) ↓", "(%) ↑", "(m³) ↑"]


def _notes(rows) -> list[str]:
    notes = []
    for r in rows:
        w, v = r["workspace"], r["velocity"]
        if v:
            p = v["protocol"]
            notes.append(f"{r['name']}: velocity {p['points_per_axis']} commands/axis in [{p['lo']}, {p['hi']}], "
                         f"warm-up {p['warmup_s']} s, settle {p['settle_s']} s, measure {p['measure_s']} s; "
                         f"falls {v['falls']}")
        if w:
            p, c = w["protocol"], w["choices"]
            notes.append(f"{r['name']}: workspace {p['discovery']} discovery + {p['accuracy']} accuracy targets, "
                         f"seed {p['seed']}, pairing {c['pairing']}, hull {c['hull_points']}, combine {c['combine']}; "
                         f"hull {w['hull_vol_m3']:.3f} m³, {w['trials']} trials, {w['falls']} falls")
    return notes


def write_report(dirs, out_dir=None) -> tuple[Path, Path]:
    rows = collect(dirs)
    out = Path(out_dir) if out_dir else Path(dirs[0])
    out.mkdir(parents=True, exist_ok=True)
    md = ["| " + " | ".join(map(_md, HEADER)) + " |", "|" + "---|" * len(HEADER), "| " + " | ".join(UNITS) + " |"]
    md += ["| " + " | ".join(map(_md, [r["name"], *_cells(r)])) + " |" for r in rows]
    md += ["", *[f"- {n}" for n in _notes(rows)], ""]
    for r in rows:
        for p in r["plots"]:
            md.append(f"![{r['name']} {p.stem}]({os.path.relpath(p, out)})")
    md_path = out / "report.md"
    md_path.write_text("# Evaluation\n\n" + "\n".join(md) + "\n")
    cells = "".join(f"<th>{html.escape(h)}<br><small>{html.escape(u)}</small></th>" for h, u in zip(HEADER, UNITS))
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in [r["name"], *_cells(r)]) + "</tr>"
                   for r in rows)
    notes = "".join(f"<li>{html.escape(n)}</li>" for n in _notes(rows))
    imgs = "".join(f'<figure><img src="{html.escape(os.path.relpath(p, out))}" style="max-width:100%">'
                   f"<figcaption>{html.escape(r['name'])}: {p.stem}</figcaption></figure>"
                   for r in rows for p in r["plots"])
    html_path = out / "report.html"
    html_path.write_text("<!doctype html><meta charset='utf-8'><title>Evaluation</title>"
                         "<style>table{border-collapse:collapse}td,th{border:1px solid #999;padding:4px 8px;"
                         "text-align:center}</style><h1>Evaluation</h1>"
                         f"<table><tr>{cells}</tr>{body}</table><ul>{notes}</ul>{imgs}")
    return md_path, html_path
