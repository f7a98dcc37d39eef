"""The whole-body stability reward stack (paper appendix B.5), switchable per policy.

    com_in_support_polygon             +0.2   exp(-d^2/s^2), d = horizontal distance of the
                                              whole-body CoM to the AABB of active foot contacts
                                              (force > 20 N), minus a 5 cm tolerance, s = 0.1
    capture_point_in_support_polygon   +0.3   same kernel on the LIPM capture point
                                              CP = CoM_xy + dCoM_xy / sqrt(g / h_CoM) (force > 50 N)
    ankle_hip_step                     +0.2   ankle -> hip -> step strategy hierarchy (below)
    linear_momentum_change             -1e-6  |dp/dt|^2,  p = sum_i m_i v_i
    angular_momentum_change            -1e-5  |dL/dt|^2,  L = sum_i (r_i - r_CoM) x m_i v_i (orbital)

The pure functions (`support_aabb`, `aabb_distance`, `capture_point`, `linear_momentum`,
`angular_momentum`, `strategy_hierarchy`) take plain tensors so tests can check them on
constructed states; the env-level terms read the mjlab entity (per-env masses from the
model, so mass randomisation and payloads are included) and the feet contact sensor.

ankle_hip_step, our concrete reading of the paper's one-line kernel (all parts in [0, 1]):
  drift d = CP - support centre (xy); corrective axis e = z x d/|d| (a fall along d rotates the
  body about e; the actuator torque on the foot about +e pushes the CoP toward d and brakes it).
  ankle score  A = clip(tau_ankle_w . e / tau_max, 0, 1) summed over stance feet (clipped);
  ankle saturation s_a = max(|tau_ankle| / tau_lim, CoP offset |tau_ankle_xy| / (F_n l_foot),
                             friction ratio |F_t| / (mu F_n)), mu = 0.7, clipped to [0, 1];
  hip score    H = clip(tau_hip_w . e / tau_max, 0, 1); hip saturation s_h = |tau_hip| / tau_lim;
  step score   S = clip(v_swing . (CP - p_swing)/|CP - p_swing| / v_ref, 0, 1) for the unloaded foot;
  r = (1 - s_a) A + s_a (1 - s_h) H + s_a s_h S.
No wall/table contact sensor exists in our scenes, so the capture-point term's "full reward
when leaning" branch and the hand-contact polygon extension are hooks that default off.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

GRAVITY = 9.81
FOOT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")
ANKLE_JOINTS = (("left_ankle_roll_joint", "left_ankle_pitch_joint"),
                ("right_ankle_roll_joint", "right_ankle_pitch_joint"))
HIP_JOINTS = ("left_hip_roll_joint", "left_hip_pitch_joint", "right_hip_roll_joint", "right_hip_pitch_joint")


@dataclass(frozen=True)
class StabilityCfg:
    enabled: bool = False
    weights: dict = field(default_factory=lambda: {
        "com_in_support_polygon": 0.2,
        "capture_point_in_support_polygon": 0.3,
        "ankle_hip_step": 0.2,
        "linear_momentum_change": -1e-6,
        "angular_momentum_change": -1e-5,
    })
    com_force_threshold: float = 20.0     # N
    cp_force_threshold: float = 50.0      # N
    com_tolerance: float = 0.05           # m
    sigma: float = 0.1                    # m
    friction_mu: float = 0.7
    step_velocity_ref: float = 0.5        # m/s, swing speed toward the CP that earns the full step score
    sensor_name: str = "feet_ground_contact"


# ----------------------------------------------------------------------------- pure math

def support_aabb(corners_w: torch.Tensor, active: torch.Tensor):
    """corners_w [N, F, C, 3] foot-contact corners (world); active [N, F] bool.
    Returns (lo [N, 2], hi [N, 2], any_active [N]); inactive feet do not count."""
    xy = corners_w[..., :2]
    big = torch.finfo(xy.dtype).max
    m = active[..., None, None]
    lo = torch.where(m, xy, torch.full_like(xy, big)).amin(dim=(1, 2))
    hi = torch.where(m, xy, torch.full_like(xy, -big)).amax(dim=(1, 2))
    return lo, hi, active.any(-1)


def aabb_distance(p: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    """Euclidean distance of p [N, 2] to the box [lo, hi] (0 inside)."""
    gap = torch.maximum(lo - p, torch.zeros_like(p)) + torch.maximum(p - hi, torch.zeros_like(p))
    return torch.linalg.vector_norm(gap, dim=-1)


def in_support_kernel(p, corners_w, active, tolerance: float, sigma: float) -> torch.Tensor:
    lo, hi, any_active = support_aabb(corners_w, active)
    d = (aabb_distance(p, lo, hi) - tolerance).clamp_min(0.0)
    return torch.where(any_active, torch.exp(-d.square() / sigma**2), torch.zeros_like(d))


def capture_point(com_xy: torch.Tensor, com_vel_xy: torch.Tensor, com_height: torch.Tensor,
                  g: float = GRAVITY) -> torch.Tensor:
    """LIPM capture point CoM_xy + v_xy / omega0, omega0 = sqrt(g / h)."""
    omega0 = torch.sqrt(g / com_height.clamp_min(1e-3))
    return com_xy + com_vel_xy / omega0.unsqueeze(-1)


def whole_body_com(mass: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
    """mass [N, B], pos [N, B, 3] -> [N, 3]."""
    return (mass.unsqueeze(-1) * pos).sum(1) / mass.sum(1, keepdim=True)


def linear_momentum(mass: torch.Tensor, vel: torch.Tensor) -> torch.Tensor:
    return (mass.unsqueeze(-1) * vel).sum(1)


def angular_momentum(mass: torch.Tensor, pos: torch.Tensor, vel: torch.Tensor) -> torch.Tensor:
    """Orbital angular momentum about the whole-body CoM (spin term omitted)."""
    r = pos - whole_body_com(mass, pos).unsqueeze(1)
    return torch.cross(r, mass.unsqueeze(-1) * vel, dim=-1).sum(1)


def _unit(v: torch.Tensor) -> torch.Tensor:
    return v / torch.linalg.vector_norm(v, dim=-1, keepdim=True).clamp_min(1e-6)


def strategy_hierarchy(cp_xy, support_center_xy, ankle_tau_w, ankle_tau_lim, hip_tau_w, hip_tau_lim,
                       normal_force, tangential_force, stance, foot_half_length, swing_vel_xy, swing_pos_xy,
                       mu: float = 0.7, v_ref: float = 0.5):
    """Ankle -> hip -> step (module docstring). Shapes: cp/support [N, 2]; ankle_tau_w [N, F, 3]
    world torque on each foot; ankle_tau_lim [N, F]; hip_tau_w [N, 3] (summed, world); hip_tau_lim [N];
    normal/tangential force [N, F]; stance [N, F] bool; foot_half_length scalar; swing_* [N, 2].
    Returns (reward [N], parts dict)."""
    drift = cp_xy - support_center_xy
    e = _unit(torch.stack([-drift[:, 1], drift[:, 0]], -1))            # z x d
    e3 = torch.cat([e, torch.zeros_like(e[:, :1])], -1)
    st = stance.to(ankle_tau_w.dtype)
    ankle_proj = (ankle_tau_w * e3.unsqueeze(1)).sum(-1) / ankle_tau_lim    # [N, F]
    A = (ankle_proj.clamp(0, 1) * st).sum(-1).clamp(0, 1)
    tau_ratio = torch.linalg.vector_norm(ankle_tau_w, dim=-1) / ankle_tau_lim
    fn = normal_force.clamp_min(1e-3)
    cop_ratio = torch.linalg.vector_norm(ankle_tau_w[..., :2], dim=-1) / (fn * foot_half_length)
    fric_ratio = tangential_force / (mu * fn)
    sat_foot = torch.maximum(torch.maximum(tau_ratio, cop_ratio), fric_ratio).clamp(0, 1)
    # a foot off the ground cannot apply ankle strategy: saturated
    sat_foot = torch.where(stance, sat_foot, torch.ones_like(sat_foot))
    s_a = sat_foot.amin(-1)        # the best stance foot decides
    H = ((hip_tau_w * e3).sum(-1) / hip_tau_lim).clamp(0, 1)
    s_h = (torch.linalg.vector_norm(hip_tau_w, dim=-1) / hip_tau_lim).clamp(0, 1)
    to_cp = _unit(cp_xy - swing_pos_xy)
    S = ((swing_vel_xy * to_cp).sum(-1) / v_ref).clamp(0, 1)
    r = (1 - s_a) * A + s_a * (1 - s_h) * H + s_a * s_h * S
    return r, {"ankle": A, "hip": H, "step": S, "ankle_saturation": s_a, "hip_saturation": s_h}


# ----------------------------------------------------------------------------- env access

def joint_torque_limits(env, entity: str = "robot", default: float = 1e3) -> torch.Tensor:
    """Nominal per-joint torque limit [J] (entity joint order) from the host model's actuator
    force ranges (JOINT transmissions)."""
    robot = env.scene[entity]
    mj = env.sim.mj_model
    by_name = {}
    for a in range(mj.nu):
        jid = int(mj.actuator_trnid[a, 0])
        if jid >= 0 and mj.actuator_forcelimited[a]:
            by_name[mj.joint(jid).name.split("/")[-1]] = float(mj.actuator_forcerange[a, 1])
    return torch.tensor([by_name.get(n, default) for n in robot.joint_names], device=env.device)


class _StabilityState:
    """Per-env cached indices and per-step quantities (computed once per step, shared by terms)."""

    def __init__(self, env, cfg: StabilityCfg) -> None:
        from handoff_tools.motion.kinematics import foot_corners_local

        robot = env.scene["robot"]
        self.env, self.cfg, self.robot = env, cfg, robot
        self.body_ids = robot.indexing.body_ids.long()
        self.foot_ids = torch.tensor(robot.find_bodies(FOOT_BODIES, preserve_order=True)[0], device=env.device)
        self.corners = torch.tensor(foot_corners_local(), dtype=torch.float32, device=env.device)   # [4, 3]
        self.half_length = float((self.corners[:, 0].max() - self.corners[:, 0].min()) / 2)
        self.ankle = [torch.tensor(robot.find_joints(j, preserve_order=True)[0], device=env.device)
                      for j in ANKLE_JOINTS]
        self.hip = torch.tensor(robot.find_joints(HIP_JOINTS, preserve_order=True)[0], device=env.device)
        self.v_adr = robot.indexing.joint_v_adr.long()
        self._step = -1

    def mass(self) -> torch.Tensor:
        return self.robot.data.model.body_mass[:, self.body_ids]

    def joint_torque(self) -> torch.Tensor:
        return self.robot.data.data.qfrc_actuator[:, self.v_adr]

    def torque_limit(self) -> torch.Tensor:
        if not hasattr(self, "_lim"):
            self._lim = joint_torque_limits(self.env).unsqueeze(0)
        return self._lim.expand(self.env.num_envs, -1)

    def update(self) -> None:
        step = int(self.env.common_step_counter)
        if step == self._step:
            return
        self._step = step
        d, cfg = self.robot.data, self.cfg
        m = self.mass()
        pos, vel = d.body_com_pos_w, d.body_com_lin_vel_w
        self.com = whole_body_com(m, pos)
        self.com_vel = linear_momentum(m, vel) / m.sum(1, keepdim=True)
        self.p = linear_momentum(m, vel)
        self.L = angular_momentum(m, pos, vel)
        fpos, fquat = d.body_link_pos_w[:, self.foot_ids], d.body_link_quat_w[:, self.foot_ids]
        self.foot_pos, self.foot_quat = fpos, fquat
        from mjlab.utils.lab_api.math import quat_apply
        c = self.corners.expand(fpos.shape[0], 2, 4, 3)
        self.corners_w = fpos.unsqueeze(2) + quat_apply(fquat.unsqueeze(2).expand(-1, -1, 4, -1), c)
        force = self.env.scene[cfg.sensor_name].data.force          # [N, 2, 3] world
        self.fn = force[..., 2].clamp_min(0.0)
        self.ft = torch.linalg.vector_norm(force[..., :2], dim=-1)


def _state(env, cfg: StabilityCfg) -> _StabilityState:
    st = getattr(env, "_handoff_stability", None)
    if st is None:
        st = _StabilityState(env, cfg)
        env._handoff_stability = st
    st.update()
    return st


def com_in_support_polygon(env, cfg: StabilityCfg = StabilityCfg()) -> torch.Tensor:
    s = _state(env, cfg)
    return in_support_kernel(s.com[:, :2], s.corners_w, s.fn > cfg.com_force_threshold, cfg.com_tolerance, cfg.sigma)


def capture_point_in_support_polygon(env, cfg: StabilityCfg = StabilityCfg()) -> torch.Tensor:
    s = _state(env, cfg)
    cp = capture_point(s.com[:, :2], s.com_vel[:, :2], s.com[:, 2])
    return in_support_kernel(cp, s.corners_w, s.fn > cfg.cp_force_threshold, 0.0, cfg.sigma)


def ankle_hip_step(env, cfg: StabilityCfg = StabilityCfg()) -> torch.Tensor:
    from mjlab.utils.lab_api.math import quat_apply

    s = _state(env, cfg)
    tau, lim = s.joint_torque(), s.torque_limit()
    stance = s.fn > cfg.com_force_threshold
    lo, hi, _ = support_aabb(s.corners_w, stance)
    centre = torch.where(stance.any(-1, keepdim=True), (lo + hi) / 2, s.foot_pos[..., :2].mean(1))
    cp = capture_point(s.com[:, :2], s.com_vel[:, :2], s.com[:, 2])
    ankle_w, ankle_lim = [], []
    for k, ids in enumerate(s.ankle):       # (roll about foot x, pitch about foot y)
        local = torch.stack([tau[:, ids[0]], tau[:, ids[1]], torch.zeros_like(tau[:, ids[0]])], -1)
        ankle_w.append(quat_apply(s.foot_quat[:, k], local))
        ankle_lim.append(lim[:, ids].max(-1).values)
    ankle_w, ankle_lim = torch.stack(ankle_w, 1), torch.stack(ankle_lim, 1)
    pelvis_q = s.robot.data.root_link_quat_w
    hip_local = torch.stack([tau[:, s.hip[0]] + tau[:, s.hip[2]], tau[:, s.hip[1]] + tau[:, s.hip[3]],
                             torch.zeros_like(tau[:, 0])], -1)
    hip_w = quat_apply(pelvis_q, hip_local)
    hip_lim = 2 * lim[:, s.hip].max(-1).values
    swing = s.fn.argmin(-1)
    idx = torch.arange(swing.shape[0], device=swing.device)
    swing_vel = s.robot.data.body_link_lin_vel_w[:, s.foot_ids][idx, swing, :2]
    swing_pos = s.foot_pos[idx, swing, :2]
    r, _ = strategy_hierarchy(cp, centre, ankle_w, ankle_lim, hip_w, hip_lim, s.fn, s.ft, stance, s.half_length,
                              swing_vel, swing_pos, cfg.friction_mu, cfg.step_velocity_ref)
    return r


class _MomentumChange:
    """|dX/dt|^2 with X the whole-body linear (p) or orbital angular (L) momentum; 0 on the
    first step after a reset (no previous value)."""
    attr = "p"

    def __init__(self, cfg, env) -> None:
        self.env = env
        self.scfg: StabilityCfg = cfg.params.get("cfg", StabilityCfg())
        self.prev = None
        self.valid = torch.zeros(env.num_envs, dtype=torch.bool, device=env.device)

    def reset(self, env_ids=None) -> None:
        if env_ids is None:
            self.valid[:] = False
        else:
            self.valid[env_ids] = False

    def __call__(self, env, cfg: StabilityCfg = StabilityCfg()) -> torch.Tensor:
        x = getattr(_state(env, cfg), self.attr).clone()
        if self.prev is None:
            self.prev = x.clone()
        rate = (x - self.prev) / env.step_dt
        out = torch.where(self.valid, rate.square().sum(-1), torch.zeros_like(x[:, 0]))
        self.prev, self.valid = x, torch.ones_like(self.valid)
        return out


class linear_momentum_change(_MomentumChange):
    attr = "p"


class angular_momentum_change(_MomentumChange):
    attr = "L"


TERMS = {
    "com_in_support_polygon": com_in_support_polygon,
    "capture_point_in_support_polygon": capture_point_in_support_polygon,
    "ankle_hip_step": ankle_hip_step,
    "linear_momentum_change": linear_momentum_change,
    "angular_momentum_change": angular_momentum_change,
}


def stability_reward_terms(cfg: StabilityCfg = StabilityCfg(enabled=True)) -> dict:
    """RewardTermCfg per B.5 term (empty when cfg.enabled is False). Momentum terms already
    square the rate, so their (negative) weight makes them the paper's -|dp/dt|^2 penalties."""
    from mjlab.managers.reward_manager import RewardTermCfg

    if not cfg.enabled:
        return {}
    return {name: RewardTermCfg(func=TERMS[name], weight=w, params={"cfg": cfg}) for name, w in cfg.weights.items()}


def add_stability_rewards(env_cfg, cfg: StabilityCfg = StabilityCfg(enabled=True)):
    """Switch the stack on for any task's env cfg (WBC, loco, student): adds the B.5 terms."""
    env_cfg.rewards.update(stability_reward_terms(cfg))
    return env_cfg
