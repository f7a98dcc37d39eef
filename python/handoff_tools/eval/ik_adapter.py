"""Differential-IK arm head for baselines without pelvis-frame wrist targets (paper, app. D).

mink QP over the full model:
  * two `RelativeFrameTask`s, left/right_wrist_yaw_link rooted at the pelvis body,
    position only (orientation cost 0), cost 10, Levenberg-Marquardt damping 1e-3;
  * a `PostureTask` (cost 1e-4) toward the bent-elbow ready pose;
  * every non-arm DoF (free base, legs, waist) hard-frozen, so only the 14 arm joints move:
    by default eliminated from the QP (their step is 0; same optimum as mink's
    `DofFreezingTask` equality, which `IKConfig(reduced_qp=False)` uses, ~1e-8 rad apart);
  * joint limits from the MJCF (`ConfigurationLimit`);
  * solver damping 0.1, up to 30 iterations per call, one call per policy step (50 Hz);
  * `daqp`, falling back to `quadprog`; when both fail (infeasible QP) the call holds the
    last arm target;
  * warm start from the ready pose; the IK's arm configuration persists across calls (it
    is not overwritten by the measured arms); the frozen waist/legs are refreshed from the
    measured state every call (they move the arms' base in the pelvis frame);
  * position only: each iteration the task target's rotation is set to the wrist's
    current rotation, so the SE(3)-log error is the pure position error (see
    `_retarget_orientation`);
  * optional first-order low-pass on the output (`lowpass_tau_s`, ~0.2 s for the FALCON
    pipeline; 0 = off, the default).

QP assembly (`objective`): "closed_form" (default) builds the same objective and limits
as mink from MuJoCo's world-aligned body Jacobians in a few small array products. With the
orientation retargeted every iteration, the relative-frame error is a pure translation, so
mink's SE(3)-log Jacobian is the identity and its position rows reduce to the wrist's
world-frame position error and translational Jacobian over the arm DoFs (the pelvis
Jacobian has no arm columns); the isotropic cost makes the frame they are expressed in
irrelevant. `tests/python/test_eval_ik_adapter.py` checks H, g and the limits against
mink's own assembly; "mink" calls mink's assembly (4-5x slower per iteration, same QP).

Each iteration's joint step is scaled down to at most `max_step_rad` (0.1 rad): the full
Gauss-Newton step toward a target 0.5 m away overshoots and can wander off (an addition
the paper does not specify; set 0 to disable).

Early exit inside a call: both wrist position errors below `pos_tol` (1 mm), the QP step
below `step_tol`, or an iteration improving the worst wrist error by less than `stall_tol`
(0.1 mm: stalled at the closest point it can reach of an unreachable target). Without it
an unreachable target costs all 30 iterations on every call (~13 ms).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

ARM_JOINT_KEYS = ("shoulder", "elbow", "wrist")
WRIST_FRAMES = ("left_wrist_yaw_link", "right_wrist_yaw_link")
ROOT_FRAME = "pelvis"

# Bent-elbow ready pose (rad); unlisted arm joints 0. Away from the straight-arm elbow
# singularity and inside every limit.
READY_POSE = {
    "left_shoulder_pitch_joint": 0.2, "left_shoulder_roll_joint": 0.25, "left_elbow_joint": 1.0,
    "right_shoulder_pitch_joint": 0.2, "right_shoulder_roll_joint": -0.25, "right_elbow_joint": 1.0,
}


@dataclass
class IKConfig:
    wrist_cost: float = 10.0
    orientation_cost: float = 0.0
    posture_cost: float = 1e-4
    lm_damping: float = 1e-3
    solver_damping: float = 0.1
    max_iters: int = 30
    rate_hz: float = 50.0
    solver: str = "daqp"
    fallback_solver: str = "quadprog"
    pos_tol: float = 1e-3
    step_tol: float = 1e-6
    max_step_rad: float = 0.1     # per-iteration joint step clamp (Gauss-Newton steps overshoot far targets)
    stall_tol: float = 1e-4       # stop when an iteration improves the worst wrist error < this (m)
    lowpass_tau_s: float = 0.0
    reduced_qp: bool = True       # eliminate the frozen DoFs from the QP (same optimum; False: mink.build_ik)
    objective: str = "closed_form"  # reduced-QP assembly: "closed_form" or "mink" (identical QP)
    limit_gain: float = 0.95      # mink ConfigurationLimit's default gain
    ready_pose: dict = field(default_factory=lambda: dict(READY_POSE))

    def to_dict(self) -> dict:
        return asdict(self)


def arm_selection(motor_joint_names, cfg: IKConfig) -> tuple[np.ndarray, np.ndarray]:
    """(motor indices the head drives, their ready-pose values): shared by both heads."""
    names = list(motor_joint_names)
    arm = np.array([i for i, n in enumerate(names) if any(k in n for k in ARM_JOINT_KEYS)])
    return arm, np.array([cfg.ready_pose.get(names[i], 0.0) for i in arm])


class DiffIKArms:
    """Maps pelvis-frame wrist targets to arm joint targets (motor order)."""

    def __init__(self, model, motor_joint_names, config: IKConfig | None = None):
        import mink

        self.mink = mink
        self.cfg = cfg = config or IKConfig()
        self.model = model
        names = list(motor_joint_names)
        self.arm_motor_indices, self.ready = arm_selection(names, cfg)
        self.other_motor_indices = np.array([i for i in range(len(names)) if i not in set(self.arm_motor_indices)])
        jid = [model.joint(n).id for n in names]
        self.motor_qadr = np.array([model.jnt_qposadr[j] for j in jid])
        self.arm_qadr = self.motor_qadr[self.arm_motor_indices]
        self.other_qadr = self.motor_qadr[self.other_motor_indices]
        arm_dofs = {int(model.jnt_dofadr[jid[i]]) for i in self.arm_motor_indices}
        self.frozen_dofs = [d for d in range(model.nv) if d not in arm_dofs]
        self.arm_dofs = np.array(sorted(arm_dofs))
        self.other_range = np.array([model.jnt_range[jid[i]] for i in self.other_motor_indices])

        self.configuration = mink.Configuration(model)
        self.tasks = []
        for frame in WRIST_FRAMES:
            self.tasks.append(mink.RelativeFrameTask(frame_name=frame, frame_type="body", root_name=ROOT_FRAME,
                                                     root_type="body", position_cost=cfg.wrist_cost,
                                                     orientation_cost=cfg.orientation_cost,
                                                     lm_damping=cfg.lm_damping))
        self.posture = mink.PostureTask(model, cost=cfg.posture_cost)
        self.freeze = mink.DofFreezingTask(model, dof_indices=self.frozen_dofs)
        self.limits = [mink.ConfigurationLimit(model, gain=cfg.limit_gain)]
        # The reduced QP (see `_solve`): the limit rows that bound an arm DoF.
        G_full = self.limits[0].compute_qp_inequalities(self.configuration, 1.0 / cfg.rate_hz).G
        self._limit_rows = np.flatnonzero(np.any(G_full[:, self.arm_dofs] != 0.0, axis=1))
        self._G_arm = np.ascontiguousarray(G_full[np.ix_(self._limit_rows, self.arm_dofs)])
        if cfg.objective not in ("closed_form", "mink"):
            raise ValueError(f"IKConfig.objective must be 'closed_form' or 'mink', not {cfg.objective!r}")
        # Closed-form assembly: arm DoFs are hinges, so dof i <-> one qpos slot.
        arm_jnt = [jid[i] for i in self.arm_motor_indices]
        self._arm_dof_qadr = np.array([model.jnt_qposadr[j] for j in sorted(arm_jnt, key=lambda j: model.jnt_dofadr[j])])
        lim = self.limits[0]
        self._arm_lower = lim.lower[self._arm_dof_qadr]
        self._arm_upper = lim.upper[self._arm_dof_qadr]
        self._pelvis_id = model.body(ROOT_FRAME).id
        self._wrist_ids = [model.body(f).id for f in WRIST_FRAMES]
        self._jacp = np.zeros((3, model.nv))
        self._H = np.empty((len(self.arm_dofs), len(self.arm_dofs)))
        self._g = np.empty(len(self.arm_dofs))
        self.dt = 1.0 / cfg.rate_hz
        self.stats = {"calls": 0, "iterations": 0, "fallbacks": 0, "infeasible": 0}
        self.targets = (np.zeros(3), np.zeros(3))
        self.reset(None)

    # ------------------------------------------------------------------ API
    def reset(self, q_motor) -> None:
        """Warm start: arms at the ready pose, the rest from `q_motor` (or qpos0)."""
        q = self.model.qpos0.copy()
        if q_motor is not None:
            q[self.other_qadr] = self._clip_other(np.asarray(q_motor)[self.other_motor_indices])
        q[self.arm_qadr] = self.ready
        self.configuration.update(q)
        posture_q = q.copy()
        self.posture.set_target(posture_q)
        self.output = self.ready.copy()
        self.filtered = self.ready.copy()

    def set_targets(self, left, right) -> None:
        left, right = np.asarray(left, float).copy(), np.asarray(right, float).copy()
        self.targets = (left, right)
        for task, p in zip(self.tasks, self.targets):
            task.set_target(self.mink.SE3.from_translation(p))

    def errors(self) -> np.ndarray:
        """Position error norms of the two wrists in the IK's own configuration."""
        return np.array([float(np.linalg.norm(e)) for e in self._world_errors()])

    def _world_errors(self) -> list:
        """Each wrist's position minus its target, both in world coordinates (the pelvis
        rotation preserves the norm)."""
        d = self.configuration.data
        R, p = d.xmat[self._pelvis_id].reshape(3, 3), d.xpos[self._pelvis_id]
        return [d.xpos[w] - (p + R @ t) for w, t in zip(self._wrist_ids, self.targets)]

    def _wrist_transforms(self) -> list:
        return [self.configuration.get_transform(frame, "body", ROOT_FRAME, "body") for frame in WRIST_FRAMES]

    def step(self, q_motor=None) -> np.ndarray:
        """One 50 Hz call: refresh the frozen DoFs, iterate, return the arm targets."""
        c, cfg = self.configuration, self.cfg
        self.stats["calls"] += 1
        q = c.q.copy()
        if q_motor is not None:
            q[self.other_qadr] = self._clip_other(np.asarray(q_motor)[self.other_motor_indices])
        c.update(q)
        tasks = [*self.tasks, self.posture]
        previous = np.inf
        mink_objective = cfg.objective == "mink" or not cfg.reduced_qp
        for _ in range(cfg.max_iters):
            world_errors = self._world_errors()
            worst = max(float(np.linalg.norm(e)) for e in world_errors)
            if worst < cfg.pos_tol or previous - worst < cfg.stall_tol:
                break
            previous = worst
            if mink_objective:
                self._retarget_orientation()
            dq, fell_back = self._solve(tasks, world_errors)
            if fell_back:
                self.stats["fallbacks"] += 1
            if dq is None:
                self.stats["infeasible"] += 1
                c.update(q)            # hold the last target: undo this call's partial steps
                break
            self.stats["iterations"] += 1
            biggest = float(np.max(np.abs(dq)))
            if cfg.max_step_rad > 0 and biggest > cfg.max_step_rad:
                dq = dq * (cfg.max_step_rad / biggest)
            c.integrate_inplace(dq / self.dt, self.dt)
            if float(np.linalg.norm(dq)) < cfg.step_tol:
                break
        self.output = c.q[self.arm_qadr].copy()
        if cfg.lowpass_tau_s > 0.0:
            alpha = self.dt / (cfg.lowpass_tau_s + self.dt)
            self.filtered += alpha * (self.output - self.filtered)
        else:
            self.filtered = self.output.copy()
        return self.filtered.copy()

    def _solve(self, tasks, world_errors=None) -> tuple[np.ndarray | None, bool]:
        """One differential-IK QP: mink's objective (tasks + solver damping) and
        configuration limits, with the frozen DoFs eliminated instead of passed as the
        `DofFreezingTask` equality (`reduced_qp`, the default): the equality forces
        their step to zero, so substituting zero gives the same QP on the 14 arm DoFs
        (same optimum) for a 14-variable box-constrained solve instead of 35 variables,
        58 inequalities and 21 equalities. Returns (full-size step or None, fell back)."""
        import qpsolvers

        mink, c, cfg = self.mink, self.configuration, self.cfg
        if cfg.reduced_qp and cfg.objective == "closed_form":
            H, g = self._closed_form_objective(world_errors if world_errors is not None else self._world_errors())
            lb, ub = self._closed_form_bounds()
            problem = qpsolvers.Problem(H, g, lb=lb, ub=ub)
        elif cfg.reduced_qp:
            H, g = _qp_objective(c, tasks, cfg.solver_damping)
            h = self.limits[0].compute_qp_inequalities(c, self.dt).h[self._limit_rows]
            a = self.arm_dofs
            problem = qpsolvers.Problem(np.ascontiguousarray(H[np.ix_(a, a)]), g[a], self._G_arm, h)
        else:
            problem = mink.build_ik(c, tasks, self.dt, cfg.solver_damping, self.limits, [self.freeze])
        result = qpsolvers.solve_problem(problem, solver=cfg.solver)
        fell_back = False
        if not result.found and cfg.fallback_solver:
            fell_back = True
            result = qpsolvers.solve_problem(problem, solver=cfg.fallback_solver)
        if not result.found or result.x is None:
            return None, fell_back
        if not cfg.reduced_qp:
            return result.x, fell_back
        dq = np.zeros(self.model.nv)
        dq[self.arm_dofs] = result.x
        return dq, fell_back

    def _closed_form_objective(self, world_errors) -> tuple[np.ndarray, np.ndarray]:
        """mink's reduced QP objective (H, g) over the arm DoFs, see the module docstring:
        H = sum_w c^2 Jp_w^T Jp_w + (p^2 + damping + mu) I,  g = sum_w c^2 Jp_w^T e_w + p^2 (q - q*),
        with mu = lm * sum_w c^2 |e_w|^2 (c wrist cost, p posture cost, e_w world error)."""
        import mujoco

        cfg, d, a = self.cfg, self.configuration.data, self.arm_dofs
        H, g = self._H, self._g
        H.fill(0.0)
        g.fill(0.0)
        c2 = cfg.wrist_cost ** 2
        mu = 0.0
        for w, e in zip(self._wrist_ids, world_errors):
            mujoco.mj_jacBody(self.model, d, self._jacp, None, w)
            J = self._jacp[:, a]
            H += c2 * (J.T @ J)
            g += c2 * (J.T @ e)
            mu += cfg.lm_damping * c2 * float(e @ e)
        p2 = cfg.posture_cost ** 2
        q_arm = self.configuration.q[self._arm_dof_qadr]
        g += p2 * (q_arm - self.posture.target_q[self._arm_dof_qadr])
        H.flat[:: len(a) + 1] += p2 + cfg.solver_damping + mu
        return H.copy(), g.copy()

    def _closed_form_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """mink's `ConfigurationLimit` rows on the arm DoFs as a box on the step."""
        q_arm = self.configuration.q[self._arm_dof_qadr]
        k = self.cfg.limit_gain
        return k * (self._arm_lower - q_arm), k * (self._arm_upper - q_arm)

    def _retarget_orientation(self, transforms=None) -> None:
        """Position-only tracking: the target's rotation = the wrist's current rotation.

        mink's frame error is the SE(3) log, whose translational part mixes in the
        rotation error; with orientation cost 0 the (unweighted) rotation error still bends
        the position error away from the straight difference and the QP converges to the
        wrong point for far targets. Matching the rotation each iteration makes the error
        exactly the position difference."""
        SE3 = self.mink.SE3
        transforms = transforms if transforms is not None else self._wrist_transforms()
        for task, T, p in zip(self.tasks, transforms, self.targets):
            task.set_target(SE3.from_rotation_and_translation(T.rotation(), p))

    def frozen_q(self) -> np.ndarray:
        """The IK configuration's non-arm coordinates (free joint included)."""
        mask = np.ones(self.model.nq, bool)
        mask[self.arm_qadr] = False
        return self.configuration.q[mask].copy()

    def _clip_other(self, q_other: np.ndarray) -> np.ndarray:
        # A frozen joint outside its limit would make the limit inequality contradict the
        # freeze equality; frozen joints never move, so clipping them is only kinematic.
        lo, hi = self.other_range[:, 0], self.other_range[:, 1]
        has = hi > lo
        return np.where(has, np.clip(q_other, lo + 1e-6, hi - 1e-6), q_other)


def _qp_objective(configuration, tasks, damping):
    """mink's own QP objective assembly (what `mink.build_ik` uses)."""
    import importlib
    return importlib.import_module("mink.solve_ik")._compute_qp_objective(configuration, tasks, damping)


class CompiledIKArms:
    """The same arm head compiled (runtime/ik/diff_ik_arms.hpp): the closed-form QP
    above solved exactly by a box-QP active-set method instead of daqp/quadprog (the QP is
    strictly convex, so the optimum is the same; tests check the targets agree with this
    module's mink head). In an episode stepped in C++ it runs inside the stepper at the
    policy rate (`runs_in_stepper`), so no Python runs per policy step; elsewhere it is a
    drop-in for `DiffIKArms` (reset / set_targets / step / errors / stats)."""

    runs_in_stepper = True

    def __init__(self, model, motor_joint_names, scene_xml, config: IKConfig | None = None):
        from handoff_tools import _runtime as rt

        self.cfg = cfg = config or IKConfig()
        if not cfg.reduced_qp or cfg.solver != "daqp" or cfg.orientation_cost != 0.0:
            raise ValueError("the compiled IK head solves the reduced position-only QP; use DiffIKArms "
                             "(the mink head) for reduced_qp=False, another solver or an orientation cost")
        names = list(motor_joint_names)
        self.arm_motor_indices, self.ready = arm_selection(names, cfg)
        self.native_config = rt.DiffIkConfig()
        for key in ("wrist_cost", "posture_cost", "lm_damping", "solver_damping", "max_iters", "rate_hz", "pos_tol",
                    "step_tol", "max_step_rad", "stall_tol", "lowpass_tau_s", "limit_gain"):
            setattr(self.native_config, key, getattr(cfg, key))
        self._make_head = lambda: rt.DiffIkArms(str(scene_xml), names, [int(i) for i in self.arm_motor_indices],
                                                [float(v) for v in self.ready], self.native_config)
        self._standalone = None   # built on first use (loading the scene takes ~0.5 s)
        self._stepper = None

    @property
    def _head(self):
        if self._standalone is None:
            self._standalone = self._make_head()
        return self._standalone

    def attach(self, stepper, policy_period_ticks: int) -> None:
        """Run inside `stepper` (an EpisodeStepper) from its next POLICY entry on."""
        stepper.enable_arm_ik([int(i) for i in self.arm_motor_indices], [float(v) for v in self.ready],
                              self.native_config, int(policy_period_ticks))
        self._stepper = stepper

    def reset(self, q_motor) -> None:
        self._head.reset(None if q_motor is None else np.asarray(q_motor, float))

    def set_targets(self, left, right) -> None:
        if self._stepper is not None:
            return            # the stepper's head reads the targets from the command
        self._head.set_targets(np.asarray(left, float), np.asarray(right, float))

    def step(self, q_motor=None) -> np.ndarray:
        return self._head.step(None if q_motor is None else np.asarray(q_motor, float))

    def errors(self) -> np.ndarray:
        if self._stepper is not None:
            return np.array(self._stepper.arm_ik_errors)
        return np.array(self._head.errors())

    @property
    def stats(self) -> dict:
        return self._stepper.arm_ik_stats if self._stepper is not None else self._head.stats


def ik_adapter_factory(config: IKConfig | None = None, backend: str = "compiled"):
    """For `Episode(..., adapter_factory=...)`: an IK head on the episode's model.
    backend "compiled" (default; in the C++ stepper) or "mink" (this module's reference)."""
    if backend not in ("compiled", "mink"):
        raise ValueError(f"IK backend must be 'compiled' or 'mink', not {backend!r}")

    def make(episode):
        if backend == "compiled":
            return CompiledIKArms(episode.model, episode.robot.joint_names, episode.scene_xml, config)
        return DiffIKArms(episode.model, episode.robot.joint_names, config)
    return make
