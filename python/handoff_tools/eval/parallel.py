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
from typing import Callable, Iterator

_EPISODE = None
# Adapter name -> IK head backend (python/handoff_tools/eval/ik_adapter.py): the compiled head
# runs inside the C++ stepper; the mink head is the reference it is tested against.
IK_ADAPTERS = {"ik": "compiled", "ik-mink": "mink"}
ADAPTERS = ("none", *IK_ADAPTERS)


def adapter_factory(adapter: str, ik_lowpass_tau_s: float = 0.0):
    """`Episode(..., adapter_factory=...)` for an adapter name (None for "none")."""
    if adapter == "none":
        return None
    if adapter not in IK_ADAPTERS:
        raise ValueError(f"unknown adapter '{adapter}' (none, {', '.join(IK_ADAPTERS)})")
    from handoff_tools.eval.ik_adapter import IKConfig, ik_adapter_factory
    return ik_adapter_factory(IKConfig(lowpass_tau_s=ik_lowpass_tau_s), IK_ADAPTERS[adapter])


@dataclass(frozen=True)
class EpisodeSpec:
    """What a worker needs to build its Episode (picklable)."""
    policy: str
    adapter: str = "none"           # "none" | "ik" (compiled head) | "ik-mink" (mink reference head)
    ik_lowpass_tau_s: float = 0.0

    def build(self):
        from handoff_tools.eval.episode import Episode, EpisodeConfig
        return Episode(EpisodeConfig(policy=self.policy), adapter_factory(self.adapter, self.ik_lowpass_tau_s))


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
