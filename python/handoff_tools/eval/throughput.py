"""Throughput of the evaluation episodes: episode ticks per second against bare MuJoCo
replaying the same torques and band forces (`handoff eval throughput`,
`python -m handoff_tools.eval.throughput`).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from typing import Callable

import numpy as np

from handoff_tools.eval.episode import Episode, EpisodeConfig
from handoff_tools.eval import parallel


class RawReplay:
    """Bare MuJoCo on the episode's model from the same keyframe, replaying the episode's
    torques and band forces (so it follows the same trajectory and contacts): the reference
    for the episode loop's overhead. Steps run in C (`mujoco.rollout`), as the episode's do,
    so Python's per-step cost does not flatter the ratio; `step(rows)` continues from where
    the last call ended (state and solver warm start carried over: bit-identical to one run)."""

    def __init__(self, episode: Episode):
        mj, m = episode._mj, episode.model
        self._mj, self.model, self.pelvis = mj, m, episode.pelvis
        self.data = mj.MjData(m)
        mj.mj_resetDataKeyframe(m, self.data, episode.key)
        mj.mj_forward(m, self.data)
        full = mj.mjtState.mjSTATE_FULLPHYSICS.value
        self.state = np.empty(mj.mj_stateSize(m, full))
        mj.mj_getState(m, self.data, self.state, full)
        self.warmstart = self.data.qacc_warmstart.copy()
        self.spec = mj.mjtState.mjSTATE_CTRL.value | mj.mjtState.mjSTATE_XFRC_APPLIED.value

    def controls(self, inputs: np.ndarray) -> np.ndarray:
        """Episode input rows (ctrl, pelvis xfrc) as rollout controls (ctrl, every body's xfrc)."""
        m, n = self.model, len(inputs)
        control = np.zeros((1, n, m.nu + 6 * m.nbody))
        control[0, :, :m.nu] = inputs[:, :m.nu]
        control[0, :, m.nu + 6 * self.pelvis:m.nu + 6 * self.pelvis + 6] = inputs[:, m.nu:]
        return control

    def step(self, control: np.ndarray) -> None:
        from mujoco import rollout
        states, _ = rollout.rollout(self.model, self.data, self.state, control, control_spec=self.spec,
                                    initial_warmstart=self.warmstart)
        self.state = states[0, -1].copy()
        self.warmstart = self.data.qacc_warmstart.copy()

    @property
    def qpos(self) -> np.ndarray:
        return self.state[1:1 + self.model.nq]          # FULLPHYSICS = time, qpos, ...


def measure_throughput(policy: str = "holosoma-g1-walk", seconds: float = 10.0, adapter_factory=None,
                       command=(0.5, 0.0, 0.0), cpp_stepper: bool = True, sync: Callable[[], None] | None = None,
                       chunk_s: float = 0.5) -> dict:
    """Episode ticks/s (stand-up, then walking at `command`) vs raw MuJoCo replaying the
    same torques and band forces (`RawReplay`; identical trajectory, checked). A first,
    untimed run records the inputs; the timed run then alternates `chunk_s` of episode with
    the raw replay of the same chunk, so both see the same machine load (this VM's other
    tenants swing bare stepping by 2x within seconds). `sync()` is called before timing
    (concurrent processes start together)."""
    ep = Episode(EpisodeConfig(policy=policy, cpp_stepper=cpp_stepper), adapter_factory)
    n = int(seconds * ep.cfg.physics_hz)
    k = max(1, int(chunk_s * ep.cfg.physics_hz))
    ep.reset()
    ep.set_command(command)
    inputs = np.empty((n, ep.num_inputs))
    if ep.cfg.cpp_stepper:
        ep._advance(n, inputs=inputs)
    else:
        for i in range(n):
            ep._tick()
            inputs[i, :ep.model.nu] = ep.data.ctrl
            inputs[i, ep.model.nu:] = ep.data.xfrc_applied[ep.pelvis]
    raw = RawReplay(ep)
    controls = [raw.controls(inputs[i:i + k]) for i in range(0, n, k)]
    ep.reset()
    ep.set_command(command)
    if sync is not None:
        sync()
    episode_time = raw_time = 0.0
    for c, i in zip(controls, range(0, n, k)):
        t = time.perf_counter()
        if ep.cfg.cpp_stepper:
            ep._advance(min(k, n - i))
        else:
            for _ in range(min(k, n - i)):
                ep._tick()
        t1 = time.perf_counter()
        raw.step(c)
        t2 = time.perf_counter()
        episode_time += t1 - t
        raw_time += t2 - t1
    episode_rate, raw_rate = n / episode_time, n / raw_time
    final = ep.qpos
    return {"episode_steps_per_s": episode_rate, "raw_steps_per_s": raw_rate,
            "ratio": episode_rate / raw_rate, "sim_s_per_wall_s": episode_rate / ep.cfg.physics_hz,
            "ticks": n, "stepper": "cpp" if ep.cfg.cpp_stepper else "python",
            "same_trajectory": bool(np.array_equal(raw.qpos, final)),
            "fell": bool(final[ep.root_q + 2] < ep.cfg.fall_height_m)}


def _throughput_job(policy, seconds, adapter, cpp_stepper, barrier=None, results=None) -> dict:
    r = measure_throughput(policy, seconds, parallel.adapter_factory(adapter), cpp_stepper=cpp_stepper,
                           sync=None if barrier is None else barrier.wait)
    if results is not None:
        results.put(r)
    return r


def measure_throughput_parallel(policy: str = "holosoma-g1-walk", seconds: float = 10.0, adapter: str = "none",
                                workers: int = 2, cpp_stepper: bool = True) -> dict:
    """`measure_throughput` in `workers` concurrent processes (the protocol's set-up: every
    core busy), the episodes timed together and then the raw replays together. Per-process
    figures and the ratio of the summed rates."""
    if workers <= 1:
        runs = [_throughput_job(policy, seconds, adapter, cpp_stepper)]
    else:
        ctx = mp.get_context("spawn")
        barrier, results = ctx.Barrier(workers), ctx.Queue()
        procs = [ctx.Process(target=_throughput_job, args=(policy, seconds, adapter, cpp_stepper, barrier, results))
                 for _ in range(workers)]
        for p in procs:
            p.start()
        runs = [results.get(timeout=600) for _ in procs]
        for p in procs:
            p.join()
    episode = sum(r["episode_steps_per_s"] for r in runs)
    raw = sum(r["raw_steps_per_s"] for r in runs)
    return {"workers": workers, "adapter": adapter, "ratio": episode / raw,
            "sim_s_per_wall_s": sum(r["sim_s_per_wall_s"] for r in runs),
            "raw_sim_s_per_wall_s": sum(r["sim_s_per_wall_s"] * r["raw_steps_per_s"] / r["episode_steps_per_s"]
                                        for r in runs),
            "same_trajectory": all(r["same_trajectory"] for r in runs), "per_process": runs}


def main() -> int:
    parser = argparse.ArgumentParser(description="episode vs raw MuJoCo throughput")
    parser.add_argument("--policy", default="holosoma-g1-walk")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--adapter", choices=["none", "ik", "ik-mink"], default="none")
    parser.add_argument("--workers", type=int, default=1, help="concurrent processes")
    parser.add_argument("--python-stepper", action="store_true", help="the per-tick Python loop (no C++ stepper)")
    args = parser.parse_args()
    print(json.dumps(measure_throughput_parallel(args.policy, args.seconds, args.adapter, args.workers,
                                                 cpp_stepper=not args.python_stepper), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
