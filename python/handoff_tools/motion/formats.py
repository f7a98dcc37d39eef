"""Motion file formats -> the canonical clip (mjlab npz, body states from forward kinematics).

Readers (auto-detected by `detect_format`, or named explicitly):

  mjlab      mjlab/BeyondMimic npz: fps, joint_pos [T,29], joint_vel, body_pos_w [T,30,3],
             body_quat_w [T,30,4] wxyz, body_lin_vel_w, body_ang_vel_w. Loaded as is (float64);
             `refk=True` recomputes the body states from the root and joints.
  holosoma   holosoma's qpos-style npz: fps, joint_pos [T,36] = MuJoCo qpos (root xyz, root quat
             wxyz, 29 joints in `joint_names` order), joint_vel [T,35], body_* [T,B,...] with
             `body_names` (B = 51 incl. "world" and extra links). Joints are mapped by name, the
             30 mjlab bodies come from FK; the file's own body poses are only used as a check
             (pelvis and feet; measured on the box lift: pelvis and legs agree to 1e-5 m, but
             holosoma's waist-roll/torso links sit ~1 cm from mjlab's, arms 5 mm).
  lafan_csv  LAFAN1-retargeted G1 CSV: no header, 36 columns: root xyz (m), root quat xyzw,
             29 joints (rad, motor order); 30 fps (not stored in the file).
  bones_csv  BONES-SEED G1 CSV: header row; root translation in cm, root rotation as XYZ Euler
             angles in degrees, joints in degrees (columns found by name), 120 fps. The Euler
             convention defaults to extrinsic x-y-z (scipy "xyz", R = Rz Ry Rx; Maya's "XYZ"
             rotate order); pass euler="XYZ" for intrinsic. Units are as the format defines;
             no guessing.
  gmr_pkl    GMR/TWIST2 pickle: dict with fps, root_pos [T,3], root_rot [T,4], dof_pos [T,29]
             (+ local_body_pos, link_body_list, ignored). GMR stores xyzw, forks vary: the order
             is detected from standing frames (a standing robot's root z axis points up) and
             refused when both orders fit; pass quat_order="xyzw"/"wxyz" to override.

Writers for every format exist too (`save(clip, path, fmt)`): `handoff motion convert --to`
uses them, and the tests round-trip synthetic files through them, since no public data of the
CSV/pkl formats is available here. Every error is a ClipError naming the file and the field.
"""

from __future__ import annotations

import csv
import pickle
import re
from pathlib import Path

import numpy as np

from handoff_tools.geometry import quat_mul, quat_to_matrix, yaw_quat
from handoff_tools.motion.clip import (
    NUM_JOINTS, Clip, ClipError, from_root_and_joints, load_npz, save_npz, validate,
)

FORMATS = ("mjlab", "holosoma", "lafan_csv", "bones_csv", "gmr_pkl")
DEFAULT_FPS = {"lafan_csv": 30.0, "bones_csv": 120.0}


def _kin():
    from handoff_tools.motion.kinematics import default_kinematics

    return default_kinematics()


def _finite(where, field, a):
    a = np.asarray(a)
    if not np.issubdtype(a.dtype, np.number):
        raise ClipError(f"{where}: field '{field}' is not numeric (dtype {a.dtype})")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        idx = np.argwhere(~np.isfinite(a))[0]
        raise ClipError(f"{where}: field '{field}' has NaN/inf (first at frame {int(idx[0])}"
                        + (f", column {int(idx[1])})" if a.ndim > 1 else ")"))
    return a


def _shape(where, field, a, cols):
    if a.ndim != 2 or a.shape[1] != cols:
        hint = f" (expected {NUM_JOINTS} joints)" if cols == NUM_JOINTS else ""
        raise ClipError(f"{where}: field '{field}' has shape {a.shape}, expected [T, {cols}]{hint}")
    if a.shape[0] < 1:
        raise ClipError(f"{where}: field '{field}' has no frames")
    return a


def _fps(where, value, field="fps"):
    a = np.asarray(value)
    if a.size != 1 or not (np.issubdtype(a.dtype, np.number)) or a.dtype == bool:
        raise ClipError(f"{where}: field '{field}' must be one positive number, got {value!r}")
    f = float(a.reshape(()))
    if not np.isfinite(f) or f <= 0 or f > 10000:
        raise ClipError(f"{where}: field '{field}' must be one positive number, got {f!r}")
    return f


def _build(where, fps, root_pos, root_quat_wxyz, joints, kin=None):
    root_pos = _shape(where, "root_pos", _finite(where, "root_pos", root_pos), 3)
    root_quat_wxyz = _shape(where, "root_quat", _finite(where, "root_quat", root_quat_wxyz), 4)
    joints = _shape(where, "joint_pos", _finite(where, "joint_pos", joints), NUM_JOINTS)
    if not (root_pos.shape[0] == root_quat_wxyz.shape[0] == joints.shape[0]):
        raise ClipError(f"{where}: frame counts differ: root_pos {root_pos.shape[0]}, root_quat "
                        f"{root_quat_wxyz.shape[0]}, joint_pos {joints.shape[0]}")
    n = np.linalg.norm(root_quat_wxyz, axis=-1)
    if np.any(n < 1e-6):
        raise ClipError(f"{where}: field 'root_quat' has a zero quaternion (frame {int(np.argmax(n < 1e-6))})")
    return validate(from_root_and_joints(fps, root_pos, root_quat_wxyz / n[:, None], joints, kin), where)


# --- detection --------------------------------------------------------------------------------
def detect_format(path) -> str:
    path = Path(path)
    if not path.is_file():
        raise ClipError(f"{path}: no such file")
    head = path.read_bytes()[:4096]
    if head[:2] == b"PK":  # npz (zip)
        try:
            with np.load(path, allow_pickle=False) as d:
                files = set(d.files)
                jp = d["joint_pos"].shape if "joint_pos" in files else None
        except Exception as exc:  # noqa: BLE001
            raise ClipError(f"{path}: not a readable npz ({exc})") from exc
        if "joint_names" in files or "body_names" in files or (jp is not None and len(jp) == 2 and jp[1] == 36):
            return "holosoma"
        if "joint_pos" in files or "body_pos_w" in files:
            return "mjlab"
        raise ClipError(f"{path}: unknown format: npz without 'joint_pos' (fields {sorted(files)})")
    if head[:1] == b"\x80":  # pickle protocol >= 2
        return "gmr_pkl"
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        raise ClipError(f"{path}: unknown format (not npz, pickle or text CSV)") from None
    first = text.splitlines()[0] if text.strip() else ""
    cells = [c.strip() for c in first.split(",")]
    if len(cells) < 2:
        raise ClipError(f"{path}: unknown format (not npz, pickle or CSV; first line {first[:60]!r})")
    try:
        [float(c) for c in cells]
        return "lafan_csv"
    except ValueError:
        return "bones_csv"


def load(path, fmt: str | None = None, *, fps: float | None = None, quat_order: str | None = None,
         euler: str = "xyz", refk: bool = False, kin=None) -> Clip:
    """Any supported file -> validated canonical clip."""
    path = Path(path)
    fmt = fmt or detect_format(path)
    if fmt == "mjlab":
        clip = load_npz(path)
        if fps is not None:
            raise ClipError(f"{path}: field 'fps' is stored in mjlab npz; do not override it")
        if refk:
            clip = _build(str(path), clip.fps, clip.root_pos, clip.root_quat, clip.joint_pos, kin)
        return clip
    if fmt == "holosoma":
        return load_holosoma(path, kin=kin)
    if fmt == "lafan_csv":
        return load_lafan_csv(path, fps=fps or DEFAULT_FPS[fmt], kin=kin)
    if fmt == "bones_csv":
        return load_bones_csv(path, fps=fps or DEFAULT_FPS[fmt], euler=euler, kin=kin)
    if fmt == "gmr_pkl":
        return load_gmr_pkl(path, quat_order=quat_order, kin=kin)
    raise ClipError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")


def save(clip: Clip, path, fmt: str = "mjlab", **kw) -> Path:
    writers = {"mjlab": save_npz, "holosoma": save_holosoma, "lafan_csv": save_lafan_csv,
               "bones_csv": save_bones_csv, "gmr_pkl": save_gmr_pkl}
    if fmt not in writers:
        raise ClipError(f"{path}: unknown format {fmt!r} (known: {', '.join(FORMATS)})")
    return writers[fmt](clip, path, **kw)


# --- holosoma npz -----------------------------------------------------------------------------
def load_holosoma(path, kin=None, check_tol: float | None = 1e-3) -> Clip:
    """holosoma's qpos-style npz. Joints mapped by `joint_names`; with `body_names` the file's
    pelvis and foot poses are compared with our FK (`check_tol` m), catching a model mismatch."""
    path, where = Path(path), str(path)
    kin = kin or _kin()
    try:
        d = dict(np.load(path, allow_pickle=False))
    except Exception as exc:  # noqa: BLE001
        raise ClipError(f"{path}: not a readable npz ({exc})") from exc
    for f in ("fps", "joint_pos"):
        if f not in d:
            raise ClipError(f"{where}: missing field '{f}' (holosoma npz needs fps, joint_pos [T,36], joint_names)")
    fps = _fps(where, d["fps"])
    qpos = _finite(where, "joint_pos", d["joint_pos"])
    if qpos.ndim != 2 or qpos.shape[1] != 7 + NUM_JOINTS:
        raise ClipError(f"{where}: field 'joint_pos' has shape {qpos.shape}, expected [T, 36] "
                        f"(qpos: root xyz, quat wxyz, {NUM_JOINTS} joints)")
    names = [str(n) for n in d.get("joint_names", kin.joint_names)]
    if len(names) != NUM_JOINTS:
        raise ClipError(f"{where}: field 'joint_names' has {len(names)} names, expected {NUM_JOINTS} joints")
    missing = [n for n in kin.joint_names if n not in names]
    if missing:
        raise ClipError(f"{where}: field 'joint_names' lacks {missing[0]!r} ({len(missing)} G1 joints missing)")
    order = [names.index(n) for n in kin.joint_names]
    clip = _build(where, fps, qpos[:, :3], qpos[:, 3:7], qpos[:, 7:][:, order], kin)
    if check_tol is not None and "body_names" in d and "body_pos_w" in d:
        bnames = [str(n) for n in d["body_names"]]
        bpos = np.asarray(d["body_pos_w"], dtype=float)
        for b in ("pelvis", "left_ankle_roll_link", "right_ankle_roll_link"):
            if b in bnames and b in kin.body_names:
                err = np.abs(bpos[:, bnames.index(b)] - clip.body_pos_w[:, kin.body_names.index(b)]).max()
                if err > check_tol:
                    raise ClipError(f"{where}: field 'body_pos_w' ({b}) differs from G1 forward kinematics by "
                                    f"{err:.4f} m: the file's robot model is not mjlab's G1")
    return clip


def save_holosoma(clip: Clip, path, kin=None) -> Path:
    kin = kin or _kin()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    qpos = np.concatenate([clip.root_pos, clip.root_quat, clip.joint_pos], 1)
    np.savez(path, fps=np.array([int(round(clip.fps))]), joint_pos=qpos,
             joint_vel=np.concatenate([clip.body_lin_vel_w[:, 0], clip.body_ang_vel_w[:, 0], clip.joint_vel], 1),
             body_pos_w=np.concatenate([np.zeros((clip.num_frames, 1, 3)), clip.body_pos_w], 1),
             body_quat_w=np.concatenate([np.tile([1.0, 0, 0, 0], (clip.num_frames, 1, 1)), clip.body_quat_w], 1),
             joint_names=np.array(kin.joint_names), body_names=np.array(["world"] + kin.body_names))
    return path


# --- LAFAN1-retargeted G1 CSV -------------------------------------------------------------------
def _read_numeric_csv(path, where, skip_header=False):
    rows = []
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None) if skip_header else None
        for i, row in enumerate(reader):
            if not row or all(not c.strip() for c in row):
                continue
            try:
                rows.append([float(c) if c.strip() else np.nan for c in row])
            except ValueError:
                raise ClipError(f"{where}: row {i + 1 + bool(skip_header)} is not numeric: {row[:4]}...") from None
    if not rows:
        raise ClipError(f"{where}: no data rows")
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        raise ClipError(f"{where}: rows have differing column counts {sorted(widths)}")
    return header, np.array(rows)


def load_lafan_csv(path, fps: float = 30.0, kin=None) -> Clip:
    where = str(path)
    fps = _fps(where, fps)
    _, a = _read_numeric_csv(path, where)
    if a.shape[1] != 7 + NUM_JOINTS:
        raise ClipError(f"{where}: field 'columns' has {a.shape[1]} columns, expected 36 = root xyz (3) + "
                        f"quat xyzw (4) + {NUM_JOINTS} joints; {a.shape[1] - 7} joints found")
    _finite(where, "root_pos (columns 0-2)", a[:, :3])
    _finite(where, "root_quat (columns 3-6)", a[:, 3:7])
    _finite(where, "joint_pos (columns 7-35)", a[:, 7:])
    return _build(where, fps, a[:, :3], a[:, [6, 3, 4, 5]], a[:, 7:], kin)


def save_lafan_csv(clip: Clip, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    q = clip.root_quat
    a = np.concatenate([clip.root_pos, q[:, [1, 2, 3, 0]], clip.joint_pos], 1)
    np.savetxt(path, a, delimiter=",", fmt="%.10g")
    return path


# --- BONES-SEED G1 CSV ----------------------------------------------------------------------------
_ROOT_ALIASES = {
    "tx": ("root_tx", "root_translatex", "root_pos_x", "root_x", "pelvis_tx", "tx", "translatex", "pos_x"),
    "ty": ("root_ty", "root_translatey", "root_pos_y", "root_y", "pelvis_ty", "ty", "translatey", "pos_y"),
    "tz": ("root_tz", "root_translatez", "root_pos_z", "root_z", "pelvis_tz", "tz", "translatez", "pos_z"),
    "rx": ("root_rx", "root_rotatex", "root_rot_x", "pelvis_rx", "rx", "rotatex", "rot_x"),
    "ry": ("root_ry", "root_rotatey", "root_rot_y", "pelvis_ry", "ry", "rotatey", "rot_y"),
    "rz": ("root_rz", "root_rotatez", "root_rot_z", "pelvis_rz", "rz", "rotatez", "rot_z"),
}
_IGNORED = ("frame", "time", "timestamp", "t")


def _norm(name: str) -> str:
    n = name.strip().lower()
    n = re.sub(r"\s*[\(\[].*?[\)\]]\s*", "", n)          # "(deg)", "[cm]"
    n = re.sub(r"[\s\.\-]+", "_", n)
    for suffix in ("_dof", "_deg", "_angle", "_cm"):
        if n.endswith(suffix):
            n = n[: -len(suffix)]
    return n


def load_bones_csv(path, fps: float = 120.0, euler: str = "xyz", kin=None) -> Clip:
    from scipy.spatial.transform import Rotation

    where = str(path)
    kin = kin or _kin()
    fps = _fps(where, fps)
    header, a = _read_numeric_csv(path, where, skip_header=True)
    if header is None or len(header) != a.shape[1]:
        raise ClipError(f"{where}: field 'header' has {0 if header is None else len(header)} names for "
                        f"{a.shape[1]} columns")
    names = [_norm(h) for h in header]
    col = {}
    for key, aliases in _ROOT_ALIASES.items():
        hit = [i for i, n in enumerate(names) if n in aliases]
        if not hit:
            raise ClipError(f"{where}: field 'root {key}' not in the header (accepted names: {', '.join(aliases[:3])}, ...)")
        col[key] = hit[0]
    jcols = []
    for j in kin.joint_names:
        cands = (j, j.removesuffix("_joint"))
        hit = [i for i, n in enumerate(names) if n in cands]
        if not hit:
            joints_found = sum(1 for n in names if n.endswith(("_joint",)) or n + "_joint" in kin.joint_names)
            raise ClipError(f"{where}: field '{j}' not in the header ({joints_found} of {NUM_JOINTS} G1 joint "
                            f"columns found)")
        jcols.append(hit[0])
    known = set(col.values()) | set(jcols)
    extra = [header[i] for i in range(len(header)) if i not in known and names[i] not in _IGNORED]
    if extra:
        raise ClipError(f"{where}: field {extra[0]!r} is not a root or G1 joint column "
                        f"({len(extra)} unknown columns; wrong joint count?)")
    t = _finite(where, "root translation", a[:, [col["tx"], col["ty"], col["tz"]]]) / 100.0
    e = _finite(where, "root rotation", a[:, [col["rx"], col["ry"], col["rz"]]])
    j = np.deg2rad(_finite(where, "joint_pos", a[:, jcols]))
    if euler.lower() != "xyz":
        raise ClipError(f"{where}: euler order must be 'xyz' (extrinsic) or 'XYZ' (intrinsic), got {euler!r}")
    xyzw = Rotation.from_euler(euler, e, degrees=True).as_quat()
    return _build(where, fps, t, xyzw[:, [3, 0, 1, 2]], j, kin)


def save_bones_csv(clip: Clip, path, euler: str = "xyz", kin=None) -> Path:
    from scipy.spatial.transform import Rotation

    kin = kin or _kin()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    q = clip.root_quat
    e = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler(euler, degrees=True)
    header = ["Frame", "root_translateX", "root_translateY", "root_translateZ",
              "root_rotateX", "root_rotateY", "root_rotateZ"] + [n.removesuffix("_joint") + "_dof" for n in kin.joint_names]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for t in range(clip.num_frames):
            w.writerow([t] + [f"{v:.10g}" for v in np.concatenate([clip.root_pos[t] * 100.0, e[t],
                                                                      np.rad2deg(clip.joint_pos[t])])])
    return path


# --- GMR / TWIST2 pkl -----------------------------------------------------------------------------
def _tilt_deg(q_wxyz):
    """Angle between the root z axis and world up, degrees."""
    R = quat_to_matrix(q_wxyz)
    return np.rad2deg(np.arccos(np.clip(R[..., 2, 2], -1, 1)))


def detect_quat_order(root_rot, root_z, where="<pkl>", upright_deg=25.0):
    """'xyzw' or 'wxyz' from standing frames: the frames with the highest root (root z within
    5 cm of the clip's top and above 0.5 m), where a standing robot's root z axis points up.
    Refuses (ClipError) when both readings, or neither, are upright there."""
    root_rot = np.asarray(root_rot, dtype=float)
    z = np.asarray(root_z, dtype=float)
    standing = (z >= z.max() - 0.05) & (z > 0.5)
    if not standing.any():
        raise ClipError(f"{where}: field 'root_rot' quaternion order is ambiguous: no standing frames "
                        f"(root z max {z.max():.2f} m); pass quat_order='xyzw' or 'wxyz'")
    r = root_rot[standing]
    tilt = {"xyzw": np.median(_tilt_deg(r[:, [3, 0, 1, 2]])), "wxyz": np.median(_tilt_deg(r))}
    ok = [k for k, v in tilt.items() if v < upright_deg]
    if len(ok) == 1:
        return ok[0]
    why = "both readings are upright (heading near 0 or 180 deg)" if ok else "neither reading is upright"
    raise ClipError(f"{where}: field 'root_rot' quaternion order is ambiguous: {why} on {int(standing.sum())} "
                    f"standing frames (median tilt xyzw {tilt['xyzw']:.1f} deg, wxyz {tilt['wxyz']:.1f} deg); "
                    f"pass quat_order='xyzw' or 'wxyz'")


class _SafeUnpickler(pickle.Unpickler):
    """Plain containers and numpy arrays only: motion pickles come from strangers."""
    ALLOWED = {("numpy", "ndarray"), ("numpy", "dtype"), ("numpy.core.multiarray", "_reconstruct"),
               ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"),
               ("numpy._core.multiarray", "scalar"), ("builtins", "list"), ("builtins", "dict"),
               ("builtins", "tuple"), ("collections", "OrderedDict"), ("_codecs", "encode")}

    def find_class(self, module, name):
        if (module, name) in self.ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to unpickle {module}.{name}")


def load_gmr_pkl(path, quat_order: str | None = None, kin=None) -> Clip:
    where = str(path)
    try:
        with open(path, "rb") as fh:
            d = _SafeUnpickler(fh).load()
    except Exception as exc:  # noqa: BLE001
        raise ClipError(f"{where}: not a readable motion pickle ({exc})") from exc
    if not isinstance(d, dict):
        raise ClipError(f"{where}: unknown format: pickle holds {type(d).__name__}, expected a dict")
    for f in ("fps", "root_pos", "root_rot", "dof_pos"):
        if f not in d:
            raise ClipError(f"{where}: missing field '{f}' (GMR pkl needs fps, root_pos, root_rot, dof_pos)")
    fps = _fps(where, d["fps"])
    root_pos = _shape(where, "root_pos", _finite(where, "root_pos", d["root_pos"]), 3)
    root_rot = _shape(where, "root_rot", _finite(where, "root_rot", d["root_rot"]), 4)
    dof = _shape(where, "dof_pos", _finite(where, "dof_pos", d["dof_pos"]), NUM_JOINTS)
    if quat_order is None:
        quat_order = detect_quat_order(root_rot, root_pos[:, 2], where)
    if quat_order not in ("xyzw", "wxyz"):
        raise ClipError(f"{where}: quat_order must be 'xyzw' or 'wxyz', got {quat_order!r}")
    q = root_rot[:, [3, 0, 1, 2]] if quat_order == "xyzw" else root_rot
    return _build(where, fps, root_pos, q, dof, kin)


def save_gmr_pkl(clip: Clip, path, quat_order: str = "xyzw", kin=None) -> Path:
    kin = kin or _kin()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    q = clip.root_quat[:, [1, 2, 3, 0]] if quat_order == "xyzw" else clip.root_quat
    R = quat_to_matrix(clip.root_quat)
    local = np.einsum("tji,tbj->tbi", R, clip.body_pos_w - clip.root_pos[:, None])
    d = {"fps": int(round(clip.fps)), "root_pos": clip.root_pos.copy(), "root_rot": q.copy(),
         "dof_pos": clip.joint_pos.copy(), "local_body_pos": local, "link_body_list": list(kin.body_names)}
    with open(path, "wb") as fh:
        pickle.dump(d, fh, protocol=4)
    return path


def transform_clip(clip: Clip, yaw: float = 0.0, offset=(0.0, 0.0, 0.0), kin=None) -> Clip:
    """The clip rotated about world z by yaw and shifted (body states re-derived by FK)."""
    R = quat_to_matrix(yaw_quat(yaw))
    pos = clip.root_pos @ R.T + np.asarray(offset)
    quat = quat_mul(np.broadcast_to(yaw_quat(yaw), clip.root_quat.shape), clip.root_quat)
    return from_root_and_joints(clip.fps, pos, quat, clip.joint_pos, kin)
