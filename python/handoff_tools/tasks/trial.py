"""One task trial, independent of how the world is stepped: the plan, the planner runner,
the push, fall and time-limit checks, the judgement and the per-seed result.

A `World` is the robot link seen from the planner: `start()` (stand up, policy on),
`observe()`, `send(output)`, `advance()` (0.02 s of sim time), `push(force, s)`,
`objects()` (ground truth for the judgement) and `close()`. tasks/inprocess.py steps the
C++ episode stepper; tasks/lcm_world.py talks to handoff-runtime and the bridge over LCM.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from handoff_tools.config_fields import load_yaml
from handoff_tools.planner import skills as sk
from handoff_tools.planner.arm_reach import ArmModel
from handoff_tools.planner.errors import PlannerError
from handoff_tools.planner.perception import Perception, PerceptionConfig
from handoff_tools.planner.reasoner import Reasoner
from handoff_tools.planner.runner import Observation, Output, PlanRunner, RunnerConfig
from handoff_tools.planner.waypoint_tracker import TrackerConfig, VelocityLimits
from handoff_tools.run_protocol import COMMAND_PERIOD_S
from handoff_tools.tasks.catalog import ObjectState, TaskSpec, judge
from handoff_tools.tasks.scenes import TaskScene

FALL_HEIGHT_M = 0.45
STAND_Z = 0.76


class World(Protocol):
    model: object
    joint_names: list[str]

    def observe(self) -> Observation: ...
    def send(self, output: Output) -> None: ...
    def advance(self) -> None: ...
    def push(self, force, duration_s: float) -> None: ...
    def objects(self) -> dict[str, ObjectState]: ...


def stance_range(policy: str) -> tuple[float, float]:
    """The controller's root-height range: the contract's `stance` section when it is enabled,
    else the nominal height only (a controller without a stance holds just that)."""
    from handoff_tools.policy.registry import resolve_policy

    raw = load_yaml(resolve_policy(policy)) or {}
    stance = raw.get("stance") or {}
    if stance.get("enabled") and "min_height" in stance:
        return float(stance["min_height"]), max(STAND_Z, float(stance.get("max_height", STAND_Z)))
    return STAND_Z, STAND_Z


def runner_config(policy: str) -> tuple[RunnerConfig, VelocityLimits]:
    limits = VelocityLimits.from_policy(policy)
    arm = ArmModel(z_range=stance_range(policy), stand_z=STAND_Z)
    # Carry high enough that a held object clears a table top at the place stand-off.
    skill = sk.SkillConfig(arm=arm, carry_left=(0.24, 0.16, 0.18), carry_right=(0.24, -0.16, 0.18),
                           carry_both=(0.24, 0.0, 0.18))
    return RunnerConfig(skill=skill, tracker=TrackerConfig(limits=limits)), limits


@dataclass
class TrialResult:
    seed: int
    success: bool
    reason: str
    phases: list[dict] = field(default_factory=list)
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    plan: list[str] = field(default_factory=list)
    goals: list[dict] = field(default_factory=list)   # where each goal object ended, against its region

    def to_dict(self) -> dict:
        return {"seed": self.seed, "success": self.success, "reason": self.reason, "phases": self.phases,
                "sim_time_s": round(self.sim_time_s, 3), "wall_time_s": round(self.wall_time_s, 2),
                "plan": self.plan, "goals": self.goals}


def trial_scene(spec: TaskSpec, seed: int):
    """The seed's scene and its MJCF file (named by content: the same seed gives the same file)."""
    from handoff_tools.tasks.scenes import write_scene

    scene = spec.scene(np.random.default_rng(seed))
    return scene, write_scene(scene)


def make_plan(instruction: str, llm=None):
    return Reasoner(llm).plan(instruction)


def run_trial(world: World, spec: TaskSpec, scene: TaskScene, seed: int, instruction: str, policy: str,
              llm=None, perception_config: PerceptionConfig = PerceptionConfig(), on_step=None) -> TrialResult:
    """Run the plan on `world` until done, failed, fallen or out of time."""
    wall = time.monotonic()
    cfg, limits = runner_config(policy)
    result = TrialResult(seed, False, "")
    try:
        plan = make_plan(instruction, llm)
    except PlannerError as exc:
        plan = None
        result.reason = "plan: " + " ".join(str(exc).split())
    perception = Perception(world.model, config=perception_config)
    runner = None
    fell_at = None
    pushed = False
    try:
        if plan is not None:
            from handoff_tools.planner.tasks import format_task
            result.plan = [format_task(t) for t in plan.tasks]
            runner = PlanRunner(plan, perception, world.joint_names, cfg, limits)
        obs = world.observe()
        hold_ticks = int(2.0 / COMMAND_PERIOD_S)
        while True:
            if runner is not None:
                out = runner.step(obs)
            else:   # no plan: stand still (the safe hold) briefly, then stop
                out = Output(cfg.skill.rest_pose().command(), False, False)
                hold_ticks -= 1
                if hold_ticks <= 0:
                    break
            world.send(out)
            world.advance()
            obs = world.observe()
            if on_step is not None:
                on_step(obs, runner, out)
            if spec.push is not None and not pushed and runner is not None and any(
                    p.name == spec.push.after_phase and p.end_s is not None for p in runner.phases):
                world.push(spec.push.force, spec.push.duration_s)
                runner.phases.append(_phase_marker("push", obs.t))
                pushed = True
            if obs.base[2] < FALL_HEIGHT_M:
                fell_at = obs.t
                break
            if runner is not None and runner.done:
                break
            if obs.t > spec.time_limit_s:
                break
        # Let the object come to rest before judging it.
        for _ in range(int(0.5 / COMMAND_PERIOD_S)):
            world.send(runner._hold_output() if runner is not None else out)
            world.advance()
        obs = world.observe()
    finally:
        perception.close()
    result.sim_time_s = obs.t
    if runner is not None:
        result.phases = [{"phase": p.name, "start_s": round(p.start_s, 2),
                          "end_s": None if p.end_s is None else round(p.end_s, 2)} for p in runner.phases]
    result.goals = goal_report(spec, scene, world.objects())
    if result.reason:          # the plan itself failed
        return _finish(result, wall)
    phase = runner.phases[-1].name if runner.phases else "start"
    if fell_at is not None:
        result.reason = f"fell at t={fell_at:.1f} s during '{phase}'" + (" (after the push)" if pushed else "")
    elif runner.failure is not None:
        result.reason = runner.failure
    elif not runner.done:
        result.reason = f"time limit {spec.time_limit_s:.0f} s reached during '{phase}'"
    else:
        verdict = judge(spec, scene, world.objects())
        result.success = verdict is None
        result.reason = "success" if verdict is None else verdict
    return _finish(result, wall)


def goal_report(spec: TaskSpec, scene: TaskScene, objects: dict[str, ObjectState]) -> list[dict]:
    """Each goal object's final position: horizontal distance from its region's centre, height of
    its bottom above the region's top, and whether a hand still holds it."""
    out = []
    for goal in spec.goals:
        obj, region = objects[goal.object], scene.box(goal.region)
        bottom = obj.bottom(scene.box(goal.object).half_size)
        out.append({"object": goal.object, "region": goal.region, "held": bool(obj.held), "upright": obj.upright,
                    "pos": [round(float(v), 4) for v in obj.pos],
                    "from_centre_m": round(float(np.linalg.norm(obj.pos[:2] - np.array(region.pos[:2]))), 4),
                    "above_top_m": round(bottom - float(region.top), 4)})
    return out


def _phase_marker(name: str, t: float):
    from handoff_tools.planner.runner import PhaseRecord
    return PhaseRecord(name, t, t)


def _finish(result: TrialResult, wall: float) -> TrialResult:
    result.wall_time_s = time.monotonic() - wall
    return result


def object_states(model, qpos_now: np.ndarray, qpos_before: np.ndarray, dt: float, held: tuple[str, str],
                  names) -> dict[str, ObjectState]:
    out = {}
    for name in names:
        adr = model.jnt_qposadr[model.body(name).jntadr[0]]
        p, p0 = np.asarray(qpos_now[adr:adr + 3]), np.asarray(qpos_before[adr:adr + 3])
        quat = tuple(float(v) for v in qpos_now[adr + 3:adr + 7])
        out[name] = ObjectState(p.copy(), float(np.linalg.norm(p - p0) / dt), name in held, quat)
    return out
