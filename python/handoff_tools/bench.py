"""The policy loop in pure Python, for comparison with handoff-bench.

`run`: numpy ReferenceObservation -> onnxruntime InferenceSession (1 intra / 1 inter
thread, sequential) -> numpy action scale / clip / soft-limit clamp, timed per policy
step, plus raw `session.run` alone on the same inputs. Writes JSON.

`report`: merges handoff-bench's JSON and this module's JSON into one table with the
targets and PASS/MISS.

    python -m handoff_tools.bench run --policy P --json out.json [--iterations N]
    python -m handoff_tools.bench report --cpp a.json b.json --py c.json d.json [--runs ...]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from handoff_tools.paths import ROBOT_YAML

# The runtime's latency and allocation targets (docs/benchmarks.md).
TARGET_OVERHEAD_P99_US = 5.0
TARGET_PY_OVER_CPP = 10.0
TARGET_JITTER_P999_US = 200.0


def _stats(values_us) -> dict:
    """Nearest-rank percentiles, as handoff-bench computes them."""
    v = np.sort(np.asarray(values_us, dtype=float))
    n = len(v)

    def rank(q):
        return float(v[min(n - 1, max(0, math.ceil(q * n) - 1))])

    return {"count": n, "min": float(v[0]), "mean": float(v.mean()), "p50": rank(0.5), "p99": rank(0.99),
            "p999": rank(0.999), "max": float(v[-1])}


def _states(robot, count: int, seed: int = 0):
    """Default pose + small deterministic noise, the same kind of states handoff-bench uses."""
    from handoff_tools.policy.observation import RobotStateSample

    rng = np.random.default_rng(seed)
    pose = np.asarray(robot.default_pose, dtype=float)
    out = []
    for _ in range(count):
        roll, pitch = 0.03 * rng.uniform(-1, 1, 2)
        quat = np.array([math.cos(roll / 2) * math.cos(pitch / 2), math.sin(roll / 2) * math.cos(pitch / 2),
                         math.cos(roll / 2) * math.sin(pitch / 2), -math.sin(roll / 2) * math.sin(pitch / 2)])
        out.append(RobotStateSample(quat, 0.1 * rng.uniform(-1, 1, 3),
                                    pose + 0.02 * rng.uniform(-1, 1, pose.size), 0.2 * rng.uniform(-1, 1, pose.size)))
    return out


def run(policy: str, robot_yaml: str, iterations: int, cpu: int | None) -> dict:
    import onnxruntime as ort

    from handoff_tools.policy.contract import load_contract
    from handoff_tools.policy.observation import ReferenceObservation
    from handoff_tools.robot.config import load_robot

    if cpu is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cpu})  # same core as handoff-bench, one thread
    robot = load_robot(robot_yaml)
    contract = load_contract(policy)
    reference = ReferenceObservation(robot, contract)

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    session = ort.InferenceSession(contract.onnx_path, options, providers=["CPUExecutionProvider"])
    in_name, out_name = contract.input_name, contract.output_name

    motor = np.array([robot.joint_index(n) for n in contract.joint_names], dtype=int)
    scale = np.asarray(contract.action_scale, dtype=float)
    offset = np.asarray(contract.action_offset, dtype=float)
    lower = np.array([robot.joints[m].soft_pos_limit[0] for m in motor])
    upper = np.array([robot.joints[m].soft_pos_limit[1] for m in motor])
    clip = contract.action_clip
    command = np.asarray(contract.command.hold, dtype=float).copy()
    command[0], command[2] = 0.4, 0.1  # walking, as in handoff-bench
    states = _states(robot, 97)
    last_action = np.zeros(contract.num_actions)
    targets = np.asarray(robot.default_pose, dtype=float).copy()

    def step(i: int):
        nonlocal last_action
        t0 = time.perf_counter_ns()
        obs = reference.build(states[i % len(states)], command, last_action)
        feed = {in_name: obs.reshape(1, -1)}
        ti0 = time.perf_counter_ns()
        raw = session.run([out_name], feed)[0]
        ti1 = time.perf_counter_ns()
        action = raw.reshape(-1).astype(np.float64)
        if not np.all(np.isfinite(action)):
            raise RuntimeError("non-finite action")
        if clip > 0:
            action = np.clip(action, -clip, clip)
        last_action = action
        targets[motor] = np.clip(offset + scale * action, lower, upper)
        t1 = time.perf_counter_ns()
        return (t1 - t0) * 1e-3, (ti1 - ti0) * 1e-3, obs

    for i in range(200):
        step(i)
    loop_us, inner_us, seen = [], [], []
    for i in range(iterations):
        total, inner, obs = step(i)
        loop_us.append(total)
        inner_us.append(inner)
        if len(seen) < 64:
            seen.append(obs.reshape(1, -1))
    overhead = [a - b for a, b in zip(loop_us, inner_us)]

    raw_us = []
    for i in range(200 + iterations):
        feed = {in_name: seen[i % len(seen)]}
        t0 = time.perf_counter_ns()
        session.run([out_name], feed)
        t1 = time.perf_counter_ns()
        if i >= 200:
            raw_us.append((t1 - t0) * 1e-3)
    return {"policy": contract.name, "policy_path": policy, "iterations": iterations, "cpu": cpu,
            "onnxruntime": ort.__version__, "loop_us": _stats(loop_us), "raw_inference_us": _stats(raw_us),
            "overhead_per_tick_us": _stats(overhead)}


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def report(cpp_files: list[str], py_files: list[str]) -> str:
    """One table: a block per policy, C++ and Python figures side by side with targets."""
    cpp = [json.loads(Path(f).read_text()) for f in cpp_files]
    py = {d["policy"]: d for d in (json.loads(Path(f).read_text()) for f in py_files)}
    lines = []
    w = lines.append

    def row(label, s, target="", verdict=""):
        w(f"  {label:<44} {s['p50']:>9.2f} {s['p99']:>9.2f} {s['p999']:>9.2f}   {target:<14} {verdict}")

    for c in cpp:
        p = py.get(c["policy"])
        w(f"== {c['policy']}  (input {c['input_dim']}, output {c['output_dim']}; cpu {c['cpu']}"
          f"{' pinned' if c['pinned'] else ' unpinned'}; SCHED_FIFO {'granted' if c['sched_fifo'] else 'NOT granted'})")
        w(f"  {'latency, us':<44} {'p50':>9} {'p99':>9} {'p99.9':>9}   {'target':<14}")
        row("C++ policy tick (Controller::update)", c["policy_tick_us"])
        row("C++ tracker-only tick", c["tracker_tick_us"])
        row("C++ raw inference (PolicyRunner::run)", c["raw_inference_us"])
        w(f"  {'C++ policy tick / raw inference (p50)':<44} {c['tick_over_inference_p50']:>9.3f}")
        o = c["overhead_per_tick_us"]
        row("C++ overhead beyond inference (per tick)", o, f"p99 <= {TARGET_OVERHEAD_P99_US:g}",
            _verdict(o["p99"] <= TARGET_OVERHEAD_P99_US))
        row("C++ obs build + action (direct)", c["overhead_direct_us"])
        if p:
            row("Py  policy step (numpy + ort)", p["loop_us"])
            row("Py  raw inference (session.run)", p["raw_inference_us"])
            po = p["overhead_per_tick_us"]
            row("Py  overhead beyond inference", po)
            r50, r99 = po["p50"] / max(o["p50"], 1e-9), po["p99"] / max(o["p99"], 1e-9)
            w(f"  {'Py / C++ overhead ratio (p50, p99)':<44} {r50:>9.1f} {r99:>9.1f} {'':>9}   "
              f"{'>= %gx' % TARGET_PY_OVER_CPP:<14} {_verdict(min(r50, r99) >= TARGET_PY_OVER_CPP)}")
        a = c["allocations"]
        w(f"  heap allocations / tick: tracker-only {a['tracker_per_tick']:g} ({a['tracker_ticks_total']} in "
          f"{a['tracker_ticks']} ticks); policy tick {a['policy_tick_mean']:g} (max {a['policy_tick_max']}), of which "
          f"ORT Session::Run {a['ort_run_mean']:g}; ours {a['ours_per_policy_tick']:g}; obs+action {a['obs_action_total']}"
          f"   target ours 0 {_verdict(a['tracker_ticks_total'] == 0 and a['ours_per_policy_tick'] <= 0 and a['obs_action_total'] == 0)}")
        j = c["jitter_abs_us"]
        row(f"50 Hz loop |period-20ms| ({c['jitter_seconds']:g} s)", j, f"p99.9 <= {TARGET_JITTER_P999_US:g}",
            _verdict(j["p999"] <= TARGET_JITTER_P999_US))
        steal = c.get("steal_ms", -1)
        w(f"  {'50 Hz loop overruns':<44} {c['overruns']:>9}   hypervisor steal on cpu {c['cpu']} during the loop: "
          + (f"{steal:.0f} ms" if steal >= 0 else "n/a"))
        w("")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m handoff_tools.bench")
    sub = parser.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="time the pure-Python policy loop")
    r.add_argument("--policy", required=True)
    r.add_argument("--robot", default=str(ROBOT_YAML))
    r.add_argument("--iterations", type=int, default=5000)
    r.add_argument("--cpu", type=int, default=(os.cpu_count() or 1) - 1, help="pin to this CPU; -1 = no pinning")
    r.add_argument("--json", required=True)
    t = sub.add_parser("report", help="print the merged table")
    t.add_argument("--cpp", nargs="+", required=True)
    t.add_argument("--py", nargs="+", required=True)
    args = parser.parse_args(argv)
    if args.cmd == "run":
        result = run(args.policy, args.robot, args.iterations, None if args.cpu < 0 else args.cpu)
        Path(args.json).write_text(json.dumps(result, indent=1))
        print(f"python loop: {result['policy']}: step p50 {result['loop_us']['p50']:.1f} us, "
              f"overhead p50 {result['overhead_per_tick_us']['p50']:.1f} us", file=sys.stderr)
    else:
        print(report(args.cpp, args.py))
    return 0


if __name__ == "__main__":
    sys.exit(main())
