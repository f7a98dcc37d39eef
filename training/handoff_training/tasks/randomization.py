"""Domain randomisation (paper appendix C.5) and payload masses on mjlab's event system,
used by every task (`domain_rand` of WbcTaskCfg, StudentTaskCfg, LocoTaskCfg, RecoveryTaskCfg:
C.5 names no exception, and A.2 / A.4 list the DR parameters among the critics' inputs).
Every randomised value is read back from the simulator (per-env model fields / data) by
`dr_params`, a critic-only observation term; only the payload draws (which share a body with the
base-mass draw) and the lag are recorded by their events. `enabled=False`: no randomisation, the
payloads at their YAML masses, `dr_params` at nominal values (same size).

Payloads are modelled as the evaluation / deploy sim welds them (python/handoff_tools/sim/scene.py,
runtime/filter): a box of the payload's mass and half_size at `pos` in the parent body's frame.
`add_payload` folds that box into the parent body's inertial (mass, CoM `body_ipos`, principal
inertia `body_inertia` + frame `body_iquat`, per env), which is exact for the rigid dynamics: a
welded child body and its parent move as one rigid body.

The paper names the randomised quantities but not their ranges; the ranges below are ours
(mjlab's G1 velocity defaults where mjlab has one: foot friction, encoder bias) and live in
`DomainRandCfg`, which the tests pin.

critic `dr_params` layout (99-D): foot friction 1 | motor strength scale 29 | base-mass
perturbation 1 | encoder bias 29 | applied hand forces 2x3 | kp scale 29 (the paper's 95-D)
| actuation delay 1 (lag / max lag) | payload masses 3.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import NamedTuple

import torch

from handoff_tools.config_fields import load_yaml
from handoff_tools.paths import ROBOT_YAML

HAND_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")
BASE_BODY = "torso_link"
FOOT_GEOMS = tuple(f"{side}_foot{i}_collision" for side in ("left", "right") for i in range(1, 8))


class Payload(NamedTuple):
    """A rigid payload welded to `body`: a box of `mass` kg and `half_size` (m) centred at `pos`
    (m, parent body frame, box axes along the body's). pos None: a point mass at the body's CoM."""
    name: str
    body: str
    mass: float
    pos: tuple[float, float, float] | None = None
    half_size: tuple[float, float, float] = (0.0, 0.0, 0.0)


def payload_masses() -> tuple[Payload, ...]:
    """The payloads of the robot YAML (Jetson Thor compute stack + Dex1-1 grippers)."""
    data = load_yaml(ROBOT_YAML).get("payload") or {}
    if not data.get("enabled", False):
        return ()
    return tuple(Payload(m["name"], m["body"], float(m["mass"]),
                         tuple(float(v) for v in m["pos"]) if "pos" in m else None,
                         tuple(float(v) for v in m.get("half_size", (0.0, 0.0, 0.0))))
                 for m in data.get("masses", []))


@dataclass(frozen=True)
class DomainRandCfg:
    enabled: bool = True
    base_mass_add_kg: tuple[float, float] = (-1.0, 3.0)       # torso_link
    foot_friction: tuple[float, float] = (0.3, 1.2)           # absolute, mjlab G1 default
    kp_scale: tuple[float, float] = (0.8, 1.2)
    kd_scale: tuple[float, float] = (0.8, 1.2)
    motor_strength_scale: tuple[float, float] = (0.8, 1.2)    # actuator effort limits
    encoder_bias_rad: tuple[float, float] = (-0.015, 0.015)   # mjlab G1 default
    hand_force_n: tuple[float, float] = (-10.0, 10.0)         # per axis, per wrist, held per episode
    delay_max_lag: int = 4                                    # physics steps (0..20 ms at 5 ms)
    payload: bool = True
    payload_mass_scale: tuple[float, float] = (0.9, 1.1)      # around the YAML estimates
    payload_masses: tuple[Payload, ...] = field(default_factory=payload_masses)

    def __post_init__(self) -> None:
        # plain (name, body, kg[, pos, half_size]) tuples are accepted too
        object.__setattr__(self, "payload_masses", tuple(Payload(*p) for p in self.payload_masses))

    @property
    def obs_dim(self) -> int:
        return 1 + 29 + 1 + 29 + 6 + 29 + 1 + 3


class actuation_delay:
    """Reset event: one lag per env, uniform in {0..max_lag} physics steps, held for the episode."""

    def __init__(self, cfg, env) -> None:
        self.max_lag = int(cfg.params["max_lag"])

    def __call__(self, env, env_ids, max_lag: int) -> None:
        if env_ids is None:
            env_ids = torch.arange(env.num_envs, device=env.device)
        lags = torch.randint(0, max_lag + 1, (len(env_ids),), device=env.device)
        robot = env.scene["robot"]
        robot._handoff_lag = getattr(robot, "_handoff_lag", torch.zeros(env.num_envs, device=env.device))
        robot._handoff_lag[env_ids] = lags.float()
        for act in robot.actuators:
            act.set_lags(lags, env_ids)


def with_actuator_delay(env_cfg, max_lag: int):
    """Enable mjlab's per-actuator command delay buffers (lag held; set by `actuation_delay`)."""
    # A new articulation cfg, not an in-place edit: mjlab's G1 robot cfg shares one module-level
    # articulation object, so mutating it would give every later env (DR off too) delay buffers.
    robot = env_cfg.scene.entities["robot"]
    art = robot.articulation
    robot.articulation = dataclasses.replace(art, actuators=tuple(
        dataclasses.replace(a, delay_min_lag=0, delay_max_lag=max_lag, delay_hold_prob=1.0) for a in art.actuators))
    return env_cfg


def randomization_events(cfg: DomainRandCfg) -> dict:
    """mjlab EventTermCfg per randomised quantity (replaces the velocity task's DR events)."""
    from mjlab.envs.mdp import dr
    from mjlab.envs.mdp.events import apply_external_force_torque
    from mjlab.managers.event_manager import EventTermCfg
    from mjlab.managers.scene_entity_config import SceneEntityCfg

    ev = {}
    if not cfg.enabled:
        return _with_payload(ev, cfg)
    ev.update({
        "base_mass": EventTermCfg(mode="startup", func=dr.body_mass, params={
            "asset_cfg": SceneEntityCfg("robot", body_names=(BASE_BODY,)), "operation": "add",
            "ranges": cfg.base_mass_add_kg}),
        "foot_friction": EventTermCfg(mode="startup", func=dr.geom_friction, params={
            "asset_cfg": SceneEntityCfg("robot", geom_names=FOOT_GEOMS), "operation": "abs",
            "ranges": cfg.foot_friction, "shared_random": True}),
        "pd_gains": EventTermCfg(mode="startup", func=dr.pd_gains, params={
            "asset_cfg": SceneEntityCfg("robot", actuator_names=(".*",)), "kp_range": cfg.kp_scale,
            "kd_range": cfg.kd_scale, "operation": "scale"}),
        "motor_strength": EventTermCfg(mode="startup", func=dr.effort_limits, params={
            "asset_cfg": SceneEntityCfg("robot", actuator_names=(".*",)),
            "effort_limit_range": cfg.motor_strength_scale, "operation": "scale"}),
        "encoder_bias": EventTermCfg(mode="startup", func=dr.encoder_bias, params={
            "asset_cfg": SceneEntityCfg("robot"), "bias_range": cfg.encoder_bias_rad}),
        "hand_forces": EventTermCfg(mode="reset", func=apply_external_force_torque, params={
            "asset_cfg": SceneEntityCfg("robot", body_names=HAND_BODIES), "force_range": cfg.hand_force_n,
            "torque_range": (0.0, 0.0)}),
    })
    if cfg.delay_max_lag > 0:
        ev["actuation_delay"] = EventTermCfg(mode="reset", func=actuation_delay,
                                             params={"max_lag": cfg.delay_max_lag})
    return _with_payload(ev, cfg)


def _with_payload(ev: dict, cfg: DomainRandCfg) -> dict:
    """Payload masses last: they add onto the (possibly randomised) current body inertial."""
    from mjlab.managers.event_manager import EventTermCfg
    from mjlab.managers.scene_entity_config import SceneEntityCfg

    if cfg.payload:
        for p in cfg.payload_masses:
            # the mass spread is randomisation: DR off carries the YAML estimate exactly
            lo, hi = cfg.payload_mass_scale if cfg.enabled else (1.0, 1.0)
            ev[f"payload_{p.name}"] = EventTermCfg(mode="startup", func=add_payload, params={
                "asset_cfg": SceneEntityCfg("robot", body_names=(p.body,)), "mass_range": (p.mass * lo, p.mass * hi),
                "pos": p.pos, "half_size": p.half_size, "record": p.name})
    return ev


def box_inertia(mass: torch.Tensor, half_size) -> torch.Tensor:
    """Principal moments [..., 3] of solid boxes about their centre (MuJoCo's box geom inertia)."""
    h2 = torch.as_tensor(half_size, dtype=mass.dtype, device=mass.device).square()
    return mass.unsqueeze(-1) / 3.0 * torch.stack([h2[1] + h2[2], h2[0] + h2[2], h2[0] + h2[1]])


def _shift(mass: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
    """Parallel-axis term m (|d|^2 E - d d^T) [..., 3, 3]."""
    eye = torch.eye(3, dtype=d.dtype, device=d.device)
    return mass[..., None, None] * ((d * d).sum(-1)[..., None, None] * eye - d.unsqueeze(-1) * d.unsqueeze(-2))


def combine_inertials(mass, ipos, inertia, iquat, add_mass, add_pos, add_inertia):
    """A body's inertial (mass [K], CoM ipos [K, 3], principal moments [K, 3], principal frame
    iquat [K, 4] wxyz, all in the body frame) plus a rigid part (mass [K], CoM [K, 3], inertia
    about its CoM [K, 3, 3] in the body frame) -> the combined (mass, ipos, inertia, iquat).
    Full 3x3 tensors about the combined CoM (parallel-axis theorem), summed, re-diagonalised."""
    from mjlab.utils.lab_api.math import matrix_from_quat, quat_from_matrix

    m = mass + add_mass
    com = (mass.unsqueeze(-1) * ipos + add_mass.unsqueeze(-1) * add_pos) / m.unsqueeze(-1)
    rot = matrix_from_quat(iquat)
    full = rot @ torch.diag_embed(inertia) @ rot.mT + _shift(mass, ipos - com) \
        + add_inertia + _shift(add_mass, add_pos - com)
    full = 0.5 * (full + full.mT)
    # eigh on the CPU in float64: a one-off startup computation, and no cuSOLVER on the GPU
    moments, axes = torch.linalg.eigh(full.detach().cpu().double())
    axes = torch.where((torch.linalg.det(axes) < 0)[:, None, None], axes * torch.tensor([1.0, 1.0, -1.0],
                       dtype=axes.dtype), axes)      # a proper rotation (det +1), as body_iquat needs
    quat = quat_from_matrix(axes)
    quat = torch.where(quat[:, :1] < 0, -quat, quat)
    dev, dt = mass.device, mass.dtype
    return m, com, moments.to(dev, dt), quat.to(dev, dt)


def _add_payload(env, env_ids, mass_range, asset_cfg, pos=None, half_size=(0.0, 0.0, 0.0),
                 record: str | None = None) -> None:
    """Startup event: weld a payload box (mass uniform in mass_range kg, `half_size`, centred at
    `pos` in the body frame; pos None: a point mass at the body's current CoM) onto each listed
    body, folded into its per-env inertial as scene.py's welded child body would be.
    `record`: keep the draw as robot._handoff_payload[record] [N] (first body), for dr_params -
    a payload on the base body cannot be told apart from the base-mass draw in body_mass."""
    robot = env.scene[asset_cfg.name]
    if env_ids is None:
        env_ids = torch.arange(env.num_envs, device=env.device)
    gids = robot.indexing.body_ids.long()[torch.as_tensor(asset_cfg.body_ids, device=env.device).long()]
    add = torch.empty(len(env_ids), len(gids), device=env.device).uniform_(*mass_range)
    model = robot.data.model
    e, b = env_ids.long()[:, None].expand(-1, len(gids)), gids[None, :].expand(len(env_ids), -1)
    e, b, add_f = e.reshape(-1), b.reshape(-1), add.reshape(-1)
    # current values: the base-mass draw (and any earlier payload on the body) are kept
    mass, ipos = model.body_mass[e, b], model.body_ipos[e, b]
    inertia, iquat = model.body_inertia[e, b], model.body_iquat[e, b]
    at = ipos if pos is None else torch.as_tensor(pos, dtype=ipos.dtype, device=ipos.device).expand_as(ipos)
    own = torch.diag_embed(box_inertia(add_f, half_size))
    m, com, moments, quat = combine_inertials(mass, ipos, inertia, iquat, add_f, at, own)
    model.body_mass[e, b] = m
    model.body_ipos[e, b] = com
    model.body_inertia[e, b] = moments
    model.body_iquat[e, b] = quat
    if record is not None:
        store = robot.__dict__.setdefault("_handoff_payload", {})
        store.setdefault(record, torch.zeros(env.num_envs, device=env.device))[env_ids] = add[:, 0]


def _payload_event():
    from mjlab.managers.event_manager import RecomputeLevel, requires_model_fields
    # set_const: mjlab's full recompute after body_mass / body_ipos edits (subtree masses,
    # invweights, actuator_acc0)
    return requires_model_fields("body_mass", "body_ipos", "body_inertia", "body_iquat",
                                 recompute=RecomputeLevel.set_const)(_add_payload)


add_payload = _payload_event()


def apply_domain_randomization(env_cfg, cfg: DomainRandCfg = DomainRandCfg()):
    """Replace the base cfg's DR events with ours (keeps its reset / push events)."""
    for k in ("foot_friction", "encoder_bias", "base_com"):
        env_cfg.events.pop(k, None)
    env_cfg.events.update(randomization_events(cfg))
    if cfg.enabled and cfg.delay_max_lag > 0:
        with_actuator_delay(env_cfg, cfg.delay_max_lag)
    return env_cfg


def _index(env, cfg: DomainRandCfg) -> dict:
    # Cached on the env itself (not by id(env), which a later env can reuse once this one is
    # gone) and per payload list, which decides the "pay" entries.
    cache = env.__dict__.setdefault("_handoff_dr_index", {})
    key = (cfg.payload, cfg.payload_masses)
    if key not in cache:
        robot = env.scene["robot"]
        mj = env.sim.mj_model
        geom_local = robot.find_geoms(FOOT_GEOMS, preserve_order=True)[0]
        ctrl = robot.indexing.ctrl_ids.long()
        bodies = robot.indexing.body_ids.long()
        base_local = robot.find_bodies((BASE_BODY,))[0][0]
        hand_local = robot.find_bodies(HAND_BODIES, preserve_order=True)[0]
        pay = [(p.name, robot.find_bodies((p.body,))[0][0]) for p in cfg.payload_masses] if cfg.payload else []
        dev = env.device
        cache[key] = {
            "geoms": robot.indexing.geom_ids.long()[torch.tensor(geom_local, device=dev)],
            "ctrl": ctrl,
            "base": bodies[base_local], "hands": bodies[torch.tensor(hand_local, device=dev)],
            "pay": [(name, bodies[i]) for name, i in pay],
            "mass0": torch.tensor(mj.body_mass, dtype=torch.float32, device=dev),
            "kp0": torch.tensor(mj.actuator_gainprm[:, 0], dtype=torch.float32, device=dev)[ctrl],
            "force0": torch.tensor(mj.actuator_forcerange[:, 1], dtype=torch.float32, device=dev)[ctrl],
        }
    return cache[key]


def dr_params(env, cfg: DomainRandCfg = DomainRandCfg()) -> torch.Tensor:
    """Critic-only: the randomised values, read back from the simulator (layout: module doc)."""
    robot = env.scene["robot"]
    ix = _index(env, cfg)
    model, data = robot.data.model, robot.data.data
    n = env.num_envs
    friction = model.geom_friction[:, ix["geoms"], 0].mean(-1, keepdim=True)
    strength = model.actuator_forcerange[:, ix["ctrl"], 1] / ix["force0"].clamp_min(1e-6)
    base = model.body_mass[:, ix["base"]] - ix["mass0"][ix["base"]]
    drawn = getattr(robot, "_handoff_payload", {})
    pay = [drawn.get(name, torch.zeros(n, device=env.device)) for name, _ in ix["pay"]]
    # base perturbation excludes the payload carried by the base body
    base = base - sum((p for (_, b), p in zip(ix["pay"], pay) if int(b) == int(ix["base"])), torch.zeros_like(base))
    bias = robot.data.encoder_bias
    hands = data.xfrc_applied[:, ix["hands"], 0:3].reshape(n, -1)
    kp = model.actuator_gainprm[:, ix["ctrl"], 0] / ix["kp0"].clamp_min(1e-6)
    lag = getattr(robot, "_handoff_lag", torch.zeros(n, device=env.device))
    lag = (lag / max(cfg.delay_max_lag, 1)).unsqueeze(-1)
    pay_t = torch.stack(pay, -1) if pay else torch.zeros(n, 0, device=env.device)
    pay_t = torch.cat([pay_t, torch.zeros(n, 3 - pay_t.shape[1], device=env.device)], -1)
    return torch.cat([friction, strength, base.unsqueeze(-1), bias, hands, kp, lag, pay_t], -1)
