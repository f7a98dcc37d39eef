"""Worker processes for the protocols: one Episode per worker (spawn), trials as jobs.

Each trial starts from `Episode.stand_up()` (fresh physics; the worker's one configured
controller re-initialised by `activate()`, bit-identical to a fresh one), so a trial's
result depends only on its inputs: the same for any worker count, order or resume point.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

from handoff_tools.eval.errors import EvalError

_EPISODE = None
# Adapter name -> IK head backend (python/handoff_tools/eval/ik_adapter.py): the compiled head
# runs inside the C++ stepper; the mink head is the reference it is tested against.
IK_ADAPTERS = {"ik": "compiled", "ik-mink": "mink"}
ADAPTERS = ("none", *IK_ADAPTERS)


COP_FILTER_SETTINGS = ("auto", "on", "off")


def adapter_factory(adapter: str, ik_lowpass_tau_s: float = 0.0):
    """`Episode(..., adapter_factory=...)` for an adapter name (None for "none")."""
    if adapter == "none":
        return None
    if adapter not in IK_ADAPTERS:
        raise ValueError(f"unknown adapter '{adapter}' (none, {', '.join(IK_ADAPTERS)})")
    from handoff_tools.eval.ik_adapter import IKConfig, ik_adapter_factory
    return ik_adapter_factory(IKConfig(lowpass_tau_s=ik_lowpass_tau_s), IK_ADAPTERS[adapter])


def deploy_cop_filter_enabled(runtime_yaml: Path | None = None) -> bool:
    """`controller.cop_filter.enabled` of the runtime configuration the episodes load."""
    from handoff_tools import _runtime as rt
    from handoff_tools.eval.episode import DEFAULT_RUNTIME_YAML
    return rt.RuntimeFile.load(str(runtime_yaml or DEFAULT_RUNTIME_YAML)).controller.cop_filter.enabled


@dataclass(frozen=True)
class EpisodeSpec:
    """What a worker needs to build its Episode (picklable), and how the controller under
    evaluation is described in the result JSONs (`describe`)."""
    policy: str
    adapter: str = "none"           # "none" | "ik" (compiled head) | "ik-mink" (mink reference head)
    ik_lowpass_tau_s: float = 0.0
    # The deploy CoP filter: "auto" = off for an adapted-interface baseline (arms not the
    # policy's: an IK adapter or fixed arm targets), as the paper ran its baselines, and
    # the runtime configuration's setting for a native policy; "on" / "off" force it.
    cop_filter: str = "auto"
    fixed_arm_targets: str | None = None    # arms.FixedArms POSE instead of the adapter's / policy's
    # With adapter "ik": the policy observes its default arm pose instead of its arms
    # (eval/masked.py: the runtime's composite with only the mask and the IK head on).
    mask_arm_observations: bool = False

    def validate(self) -> None:
        if self.adapter not in ADAPTERS:
            raise EvalError(f"adapter: one of {', '.join(ADAPTERS)}, got {self.adapter!r}")
        if self.cop_filter not in COP_FILTER_SETTINGS:
            raise EvalError(f"--cop-filter: one of {', '.join(COP_FILTER_SETTINGS)}, got {self.cop_filter!r}")
        if self.fixed_arm_targets is not None:
            from handoff_tools.eval.arms import check_pose_spec
            check_pose_spec(self.fixed_arm_targets)
            if self.adapter != "none":
                raise EvalError("--fixed-arm-targets holds the arms itself: use it with --adapter none, "
                                f"not {self.adapter}")
        if self.mask_arm_observations and self.adapter != "ik":
            raise EvalError("--mask-arm-observations masks an IK-adapted policy: use it with --adapter ik, "
                            f"not {self.adapter}")

    @property
    def adapted_interface(self) -> bool:
        """The policy's arm targets are replaced (an IK head or fixed targets)."""
        return self.adapter != "none" or self.fixed_arm_targets is not None

    def cop_filter_enabled(self) -> bool:
        if self.cop_filter == "auto":
            return False if self.adapted_interface else deploy_cop_filter_enabled()
        return self.cop_filter == "on"

    def cop_filter_choice(self) -> str:
        on = self.cop_filter_enabled()
        if self.cop_filter != "auto":
            why = f"--cop-filter {self.cop_filter}"
        elif self.adapted_interface:
            why = "adapted-interface baseline; the paper applies the deploy filter to its own controller only"
        else:
            why = "native policy; the deploy setting, config/runtime/sim.yaml controller.cop_filter"
        return f"{'on' if on else 'off'} ({why})"

    def describe(self) -> dict:
        """The controller block of velocity.json / workspace.json (report rows group on it)."""
        arms = "policy"
        if self.fixed_arm_targets is not None:
            arms = f"fixed: {self.fixed_arm_targets}"
        elif self.adapter in IK_ADAPTERS:
            arms = f"differential IK ({IK_ADAPTERS[self.adapter]} head)"
            if self.mask_arm_observations:
                arms += ", arm observations masked (the policy sees its default arm pose)"
        return {"policy": self.policy, "adapter": self.adapter, "ik_head": IK_ADAPTERS.get(self.adapter),
                "ik_lowpass_tau_s": self.ik_lowpass_tau_s, "arms": arms, "cop_filter": self.cop_filter_enabled(),
                **({"mask_arm_observations": True} if self.mask_arm_observations else {})}

    def build(self):
        from handoff_tools.eval.episode import Episode, EpisodeConfig
        if self.mask_arm_observations:
            # The composite runs the compiled IK head itself, inside the controller.
            from handoff_tools.eval.masked import masked_contract
            return Episode(EpisodeConfig(policy=str(masked_contract(self.policy)), cop_filter=self.cop_filter_enabled()))
        factory = adapter_factory(self.adapter, self.ik_lowpass_tau_s)
        if self.fixed_arm_targets is not None:
            from handoff_tools.eval.arms import FixedArms
            spec = self.fixed_arm_targets

            def factory(episode):
                return FixedArms(episode, spec)
        return Episode(EpisodeConfig(policy=self.policy, cop_filter=self.cop_filter_enabled()), factory)


def _init(spec: EpisodeSpec) -> None:
    global _EPISODE
    _EPISODE = spec.build()


def _call(job):
    fn, args = job
    return fn(_EPISODE, *args)


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


def run_jobs(spec: EpisodeSpec, fn: Callable, jobs: list, workers: int, label: str = "eval",
             quiet: bool = False) -> Iterator:
    """Yield fn(episode, *job) for every job (completion order), with progress + ETA on stderr.
    `fn` must be a module-level function (picklable)."""
    total = len(jobs)
    start = time.monotonic()

    def progress(done: int) -> None:
        if quiet or total == 0:
            return
        elapsed = time.monotonic() - start
        eta = elapsed / done * (total - done) if done else float("nan")
        print(f"\r[{label}] {done}/{total}  elapsed {elapsed:6.1f} s  ETA {eta:6.1f} s", end="",
              file=sys.stderr, flush=True)
        if done == total:
            print(file=sys.stderr, flush=True)

    if total == 0:
        return
    if workers <= 1:
        _init(spec)
        for i, job in enumerate(jobs, 1):
            yield _call((fn, job))
            progress(i)
        return
    ctx = mp.get_context("spawn")
    with ctx.Pool(processes=min(workers, total), initializer=_init, initargs=(spec,)) as pool:
        for i, result in enumerate(pool.imap_unordered(_call, [(fn, job) for job in jobs]), 1):
            yield result
            progress(i)
