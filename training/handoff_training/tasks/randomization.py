"""Domain randomisation (paper appendix C.5) and payload masses on mjlab's event system,
used by the WBC teacher and student tasks (`WbcTaskCfg.domain_rand`, `StudentTaskCfg.domain_rand`).
Every randomised value is read back from the simulator (per-env model fields / data) by
`dr_params`, a critic-only observation term; only the payload draws (which share a body with the
base-mass draw) and the lag are recorded by their events. `enabled=False`: no randomisation, the
payloads at their YAML masses, `dr_params` at nominal values (same size).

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
from pathlib import Path

import torch
import yaml

REPO_ROOT = Path(__file__).resolve().parents[3]
ROBOT_YAML = REPO_ROOT / "config" / "robots" / "g1_29dof.yaml"
HAND_BODIES = ("left_wrist_yaw_link", "right_wrist_yaw_link")
BASE_BODY = "torso_link"
FOOT_GEOMS = tuple(f"{side}_foot{i}_collision" for side in ("left", "right") for i in range(1, 8))


def payload_masses() -> tuple[tuple[str, str, float], ...]:
    """(name, body, kg) from the robot YAML (Jetson Thor compute stack + Dex1-1 grippers)."""
    data = yaml.safe_load(ROBOT_YAML.read_text()).get("payload") or {}
    if not data.get("enabled", False):
        return ()
    return tuple((m["name"], m["body"], float(m["mass"])) for m in data.get("masses", []))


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
    payload_masses: tuple[tuple[str, str, float], ...] = field(default_factory=payload_masses)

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
    """Payload masses last: they add onto the (possibly randomised) current body mass."""
    from mjlab.managers.event_manager import EventTermCfg
    from mjlab.managers.scene_entity_config import SceneEntityCfg

    if cfg.payload:
        for name, body, kg in cfg.payload_masses:
            # the mass spread is randomisation: DR off carries the YAML estimate exactly
            lo, hi = cfg.payload_mass_scale if cfg.enabled else (1.0, 1.0)
            ev[f"payload_{name}"] = EventTermCfg(mode="startup", func=add_body_mass, params={
                "asset_cfg": SceneEntityCfg("robot", body_names=(body,)), "mass_range": (kg * lo, kg * hi),
                "record": name})
    return ev


def _add_body_mass(env, env_ids, mass_range, asset_cfg, record: str | None = None) -> None:
    """Startup event: add a point mass (uniform in mass_range, kg) at each listed body's CoM.
    `record`: keep the draw as robot._handoff_payload[record] [N] (first body), for dr_params -
    a payload on the base body cannot be told apart from the base-mass draw in body_mass."""
    robot = env.scene[asset_cfg.name]
    if env_ids is None:
        env_ids = torch.arange(env.num_envs, device=env.device)
    gids = robot.indexing.body_ids.long()[torch.as_tensor(asset_cfg.body_ids, device=env.device).long()]
    add = torch.empty(len(env_ids), len(gids), device=env.device).uniform_(*mass_range)
    model = robot.data.model
    model.body_mass[env_ids[:, None], gids[None, :]] += add
    if record is not None:
        store = robot.__dict__.setdefault("_handoff_payload", {})
        store.setdefault(record, torch.zeros(env.num_envs, device=env.device))[env_ids] = add[:, 0]


def _payload_event():
    from mjlab.managers.event_manager import RecomputeLevel, requires_model_fields
    return requires_model_fields("body_mass", recompute=RecomputeLevel.set_const)(_add_body_mass)


add_body_mass = _payload_event()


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
        pay = [(name, robot.find_bodies((b,))[0][0]) for name, b, _ in cfg.payload_masses] if cfg.payload else []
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
