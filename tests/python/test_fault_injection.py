"""Fault injection in the lockstep sim: the whole stack (handoff-sim-bridge + handoff-runtime
as processes, this test as planner and operator) under faults, each ending in a safe state,
with no crash, and with safety events that explain what happened.

Scenarios (all lockstep, so deterministic up to the wall-clock moments this driver acts):
  drop_delay      10 % of robot states withheld and every state 20 ms late (bridge
                  --drop-rate 0.1 --delay-ms 20 --seed 7): the stack keeps walking, or
                  damps with a fault reason if the walker falls.
  nan_state       5 states with NaN in q[0]: dropped and counted by the runtime's decoder,
                  the robot keeps walking.
  planner_killed  the planner stops publishing: after controller.safety.command_stale_s the
                  runtime holds ("command_stale -> hold_policy": the policy stands on the
                  contract's hold command), the robot stays upright and is not damped.
  runtime_killed  SIGKILL to the runtime mid-walk: the bridge (--controller-loss-ms) steps on
                  and its motor drivers damp after their command timeout, as the G1's do.
  push            an operator `push` mid-walk: upright in POLICY, or DAMP with the reason.
  crc             (DDS) 10 LowStates in a row with a bad CRC: the runtime damps with
                  "[crc_failures -> damp]".

Network rule as in test_bad_input.py: everything runs in a private user+network namespace
(`unshare -rn`, only `lo`). Binaries from $HANDOFF_BUILD_DIR (default build/release).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO_ROOT, skip_unless_sim_available

BUILD_DIR = Path(os.environ.get("HANDOFF_BUILD_DIR", REPO_ROOT / "build" / "release"))
RUNTIME = BUILD_DIR / "runtime" / "handoff-runtime"
BRIDGE = BUILD_DIR / "runtime" / "handoff-sim-bridge"
SCENE = BUILD_DIR / "scene" / "g1_scene.xml"
ROBOT_YAML = REPO_ROOT / "config" / "robots" / "g1_29dof.yaml"
URL = "udpm://239.255.76.67:7667?ttl=0"
NETNS_SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 239.0.0.0/8 dev lo || exit 97"
STAND_UP_S = 2.0  # config/runtime/sim.yaml controller.stand_up_duration_s

DRIVER = r"""
import json, math, os, signal, socket, subprocess, sys, time
sys.path.insert(0, ARGS["python"])
others = [n for _, n in socket.if_nameindex() if n != "lo"]
if others:
    sys.exit(f"refusing: not a private network namespace (interfaces {others})")
import lcm
from handoff_tools.lcm_types import handoff_lcm
T = handoff_lcm()
a = ARGS
lc = lcm.LCM(a["url"])
events, last = [], {"mode": None, "tick": -1, "pos": None, "quat": None, "t": 0.0, "dq": None}
lc.subscribe("HANDOFF_SAFETY_EVENT", lambda c, d: events.append(
    (lambda m: {"t": m.utime * 1e-6, "from": m.from_mode, "to": m.to_mode, "reason": m.reason})(T.safety_event_t.decode(d))))
def on_tel(c, d):
    m = T.tick_telemetry_t.decode(d)
    last["mode"] = m.mode
lc.subscribe("HANDOFF_TELEMETRY", on_tel)
new_states = []
def on_state(c, d):
    m = T.robot_state_t.decode(d)
    last.update(tick=m.tick, t=m.sim_time, pos=list(m.base_pos), quat=list(m.imu_quat), dq=list(m.dq))
    new_states.append(m.sim_time)
lc.subscribe("HANDOFF_ROBOT_STATE", on_state)

def command(vx):
    m = T.command_t()
    m.utime, m.seq = 0, 0
    m.values = [vx, 0.0, 0.0] + a["hold"][3:]
    lc.publish("HANDOFF_COMMAND", m.encode())

def operator(request, args=(0.0,) * 6):
    m = T.operator_t()
    m.utime, m.seq, m.request, m.args = 0, 0, request, list(args)
    lc.publish("HANDOFF_OPERATOR", m.encode())

rt_err, br_err = open(a["runtime_err"], "w"), open(a["bridge_err"], "w")
runtime = subprocess.Popen([a["runtime"], "--config", a["config"], "--lockstep", "--auto-start"],
                           stdout=rt_err, stderr=rt_err)
time.sleep(0.3)
bridge = subprocess.Popen([a["bridge"], "--scene", a["scene"], "--robot", a["robot"], "--config", a["config"],
                           "--lockstep", "--band", "--duration", str(a["duration"])] + a["bridge_args"],
                          stdout=br_err, stderr=br_err)
policy_t, band_off, pushed, killed = None, False, False, False
next_command_t = 0.0
deadline = time.monotonic() + a["wall_timeout"]
while bridge.poll() is None and time.monotonic() < deadline:
    lc.handle_timeout(5)
    if not new_states:
        continue
    t = new_states[-1]
    new_states.clear()
    if policy_t is None and last["mode"] == 2:
        policy_t = t
        operator("band_off")
    planner_on = not (a["scenario"] == "planner_killed" and policy_t is not None and t > policy_t + 1.0)
    if planner_on and t >= next_command_t:
        command(a["vx"] if policy_t is not None else 0.0)
        next_command_t = t + 0.02
    if a["scenario"] == "push" and policy_t is not None and not pushed and t > policy_t + 1.0:
        operator("push", (a["push_n"], 0.0, 0.0, 0.2, 0.0, 0.0))
        pushed = True
    if a["scenario"] == "runtime_killed" and policy_t is not None and not killed and t > policy_t + 1.0:
        runtime.kill()
        killed = True
bridge_timed_out = bridge.poll() is None
if bridge_timed_out:
    bridge.kill()
bridge_rc = bridge.wait()
pump_end = time.monotonic() + 0.3
while time.monotonic() < pump_end:
    lc.handle_timeout(20)
runtime_alive = runtime.poll() is None
if runtime_alive:
    runtime.send_signal(signal.SIGTERM)
    try:
        runtime.wait(timeout=10)
    except subprocess.TimeoutExpired:
        runtime.kill()
rt_err.close(); br_err.close()
print(json.dumps({"events": events, "last": last, "policy_t": policy_t, "runtime_alive": runtime_alive,
                  "runtime_rc": runtime.returncode, "bridge_rc": bridge_rc, "bridge_timed_out": bridge_timed_out,
                  "runtime_err": open(a["runtime_err"]).read(), "bridge_err": open(a["bridge_err"]).read()}))
"""


def _skip_unless_available(dds=False):
    skip_unless_sim_available(RUNTIME, BRIDGE, SCENE)
    if dds and b"dds_create_participant" not in RUNTIME.read_bytes():
        pytest.skip("this build has no DDS transport")


def run_scenario(tmp_path, scenario, bridge_args, duration, config="sim.yaml", vx=0.4, push_n=0.0, timeout=60):
    from handoff_tools.policy.contract import load_contract
    from conftest import HOLOSOMA_CONTRACT

    args = {"python": str(REPO_ROOT / "python"), "url": URL, "scenario": scenario,
            "runtime": str(RUNTIME), "bridge": str(BRIDGE), "scene": str(SCENE), "robot": str(ROBOT_YAML),
            "config": str(REPO_ROOT / "config" / "runtime" / config), "duration": duration,
            "bridge_args": bridge_args, "vx": vx, "push_n": push_n, "wall_timeout": timeout - 10,
            "hold": list(load_contract(HOLOSOMA_CONTRACT).command.hold),
            "runtime_err": str(tmp_path / "runtime.err"), "bridge_err": str(tmp_path / "bridge.err")}
    script = tmp_path / f"{scenario}.py"
    script.write_text("import json, sys\nARGS = json.loads(sys.argv[1])\n" + DRIVER)
    cmd = f"{NETNS_SETUP}\nexec \"$0\" \"$1\" \"$2\""
    result = subprocess.run(["unshare", "-rn", "sh", "-c", cmd, sys.executable, str(script), json.dumps(args)],
                            capture_output=True, text=True, cwd=REPO_ROOT, timeout=timeout)
    assert result.returncode == 0, f"driver {scenario} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}"
    out = json.loads(result.stdout.strip().splitlines()[-1])
    out["log"] = f"--- runtime ---\n{out['runtime_err']}\n--- bridge ---\n{out['bridge_err']}\nevents: {out['events']}"
    return out


def tilt(quat):
    w, x, y, z = quat
    return float(__import__("math").acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


def assert_no_crash(out, runtime_must_live=True):
    log = out["log"]
    assert not out["bridge_timed_out"], f"the lockstep sim stalled\n{log}"
    assert out["bridge_rc"] == 0, f"bridge exit {out['bridge_rc']}\n{log}"
    if runtime_must_live:
        assert out["runtime_alive"], f"the runtime died\n{log}"
        assert out["runtime_rc"] == 0, f"runtime exit {out['runtime_rc']}\n{log}"
    assert out["policy_t"] is not None, f"never reached POLICY\n{log}"


def assert_safe_end(out):
    """Upright and still controlled, or damped with a fault reason in the event log."""
    last, log = out["last"], out["log"]
    upright = last["pos"][2] > 0.55 and tilt(last["quat"]) < 0.5
    if upright and last["mode"] in (1, 2):
        return "upright"
    damps = [e for e in out["events"] if e["to"] == "DAMP" and not e["reason"].startswith("shutdown")]
    assert last["mode"] == 3 and damps, f"fell (z={last['pos'][2]:.2f}) without damping\n{log}"
    assert "->" in damps[0]["reason"], f"the damp event does not name its fault: {damps[0]}"
    return "damped"


def test_dropped_and_delayed_states(tmp_path):
    _skip_unless_available()
    out = run_scenario(tmp_path, "drop_delay", ["--drop-rate", "0.1", "--delay-ms", "20", "--seed", "7"], 5.0)
    assert_no_crash(out)
    assert "fault injection: drop 10 % of states, delay 20 ms (10 ticks), seed 7" in out["bridge_err"]
    line = [l for l in out["bridge_err"].splitlines() if "states dropped" in l][-1]
    dropped = int(line.split("fault injection: ")[1].split()[0])
    assert 150 <= dropped <= 350, line  # ~10 % of 2500 ticks
    assert_safe_end(out)


def test_nan_in_state_is_dropped_and_the_walk_goes_on(tmp_path):
    _skip_unless_available()
    out = run_scenario(tmp_path, "nan_state", ["--nan-at", "3.0", "--nan-count", "5"], 4.5)
    assert_no_crash(out)
    assert "5 NaN" in out["bridge_err"], out["log"]
    assert "dropped a message on HANDOFF_ROBOT_STATE: non-finite value" in out["runtime_err"], out["log"]
    assert assert_safe_end(out) == "upright", out["log"]


def test_planner_killed_holds_the_standing_pose(tmp_path):
    _skip_unless_available()
    out = run_scenario(tmp_path, "planner_killed", [], STAND_UP_S + 1.0 + 1.0 + 2.0 + 1.0)
    assert_no_crash(out)
    holds = [e for e in out["events"] if "[command_stale -> hold_policy]" in e["reason"]]
    assert holds and holds[0]["from"] == "POLICY" and holds[0]["to"] == "POLICY", out["log"]
    assert out["last"]["mode"] == 2, out["log"]           # standing on the policy, not damped
    assert assert_safe_end(out) == "upright", out["log"]


def test_runtime_killed_the_bridge_damps_like_the_motor_drivers(tmp_path):
    _skip_unless_available()
    out = run_scenario(tmp_path, "runtime_killed", ["--controller-loss-ms", "300"], STAND_UP_S + 3.0)
    assert_no_crash(out, runtime_must_live=False)
    err = out["bridge_err"]
    assert "the controller is gone; stepping on, the drivers hold the last command and damp" in err, out["log"]
    assert "drivers damping (no command)" in err, out["log"]
    assert out["last"]["t"] >= STAND_UP_S + 3.0 - 0.05, "the bridge must keep stepping to its duration"
    assert all(abs(v) < 20.0 for v in out["last"]["dq"]), f"joints not damped: {out['last']['dq']}"


def test_push_mid_walk(tmp_path):
    _skip_unless_available()
    out = run_scenario(tmp_path, "push", [], STAND_UP_S + 3.5, push_n=400.0)
    assert_no_crash(out)
    assert "push (400.0, 0.0, 0.0) N for 0.200 s" in out["bridge_err"], out["log"]
    assert_safe_end(out)


def test_corrupted_crc_over_dds_damps(tmp_path):
    _skip_unless_available(dds=True)
    out = run_scenario(tmp_path, "crc", ["--transport", "dds", "--corrupt-crc-at", "3.5", "--corrupt-crc-count", "10"],
                       4.5, config="sim_dds.yaml")
    assert_no_crash(out)
    assert "10 bad CRC" in out["bridge_err"], out["log"]
    damps = [e for e in out["events"] if "[crc_failures -> damp]" in e["reason"]]
    assert damps and damps[0]["to"] == "DAMP", out["log"]
    assert out["last"]["mode"] == 3, out["log"]
