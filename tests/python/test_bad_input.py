"""Bad input, end to end: refused loudly where a process must refuse, survived where it must run.

(a) handoff-runtime with a missing or mismatching policy contract exits 2 with a
    message naming the mismatch, and publishes nothing: an LCM subscriber beside it
    sees zero messages (and, as a control, does see a message another process sends).
(b) The Controller through the bindings (in process, no transport): NaN / Inf planner
    commands are rejected and counted and the previous command stays; out-of-range
    commands are clamped and counted; a state whose time stops advancing damps with a
    "stale" reason, and the damping output has no stiffness (kp = 0).
(c) Over LCM against a running handoff-runtime in lockstep: malformed bytes on the
    command / operator / robot_state topics, forged array counts, a wrong joint count,
    a NaN state, an unknown operator request, NaN / Inf / out-of-range commands. The
    runtime keeps answering states, its telemetry counts the rejected and clamped
    commands, and stderr reports every dropped message.

Network rule: every udpm socket here lives in a private user+network namespace the
test creates (`unshare -rn`, only `lo`, multicast route on it); the driver scripts
refuse to run if any other interface is visible.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import HOLOSOMA_CONTRACT, REPO_ROOT, ROBOT_YAML, skip_unless_sim_available

RUNTIME = REPO_ROOT / "build" / "release" / "runtime" / "handoff-runtime"
RUNTIME_YAML = REPO_ROOT / "config" / "runtime" / "sim.yaml"
URL = "udpm://239.255.76.67:7667?ttl=0"
NETNS_SETUP = "ip link set lo up && ip link set lo multicast on && ip route add 239.0.0.0/8 dev lo || exit 97"

DRIVER_PRELUDE = f"""
import json, math, os, signal, socket, subprocess, sys, time
sys.path.insert(0, {str(REPO_ROOT / "python")!r})
others = [n for _, n in socket.if_nameindex() if n != "lo"]
if others:
    sys.exit(f"refusing: not a private network namespace (interfaces {{others}})")
import lcm
from handoff_tools.lcm_types import handoff_lcm
T = handoff_lcm()
URL = {URL!r}
RUNTIME = {str(RUNTIME)!r}
RUNTIME_YAML = {str(RUNTIME_YAML)!r}
args = json.loads(sys.argv[1])

def pump(lc, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        lc.handle_timeout(max(1, int((end - time.monotonic()) * 1000)))
"""


def _skip_unless_namespaces():
    skip_unless_sim_available(RUNTIME)


def run_driver(tmp_path, name, body, args, timeout=60):
    """Runs DRIVER_PRELUDE + body inside a fresh private namespace; returns its last-line JSON."""
    script = tmp_path / f"{name}.py"
    script.write_text(DRIVER_PRELUDE + body)
    cmd = f"{NETNS_SETUP}\nexec \"$0\" \"$1\" \"$2\""
    result = subprocess.run(["unshare", "-rn", "sh", "-c", cmd, sys.executable, str(script), json.dumps(args)],
                            capture_output=True, text=True, cwd=REPO_ROOT, timeout=timeout)
    assert result.returncode == 0, f"driver {name} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}"
    return json.loads(result.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- (a) refusal, nothing published

REFUSAL_DRIVER = """
lc = lcm.LCM(URL)
seen = []
lc.subscribe(".*", lambda channel, data: seen.append(channel))
pump(lc, 0.3)                     # our own LCM self-test, if any
seen.clear()
results = []
for policy in args["policies"]:
    before = len(seen)
    proc = subprocess.Popen([RUNTIME, "--config", RUNTIME_YAML, "--policy", policy],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 20
    while proc.poll() is None and time.monotonic() < deadline:
        lc.handle_timeout(20)
    if proc.poll() is None:
        proc.kill()
    out, err = proc.communicate()
    pump(lc, 0.3)                 # anything it might have sent is in by now
    results.append({"policy": policy, "rc": proc.returncode, "stderr": err + out, "messages": seen[before:]})
# control: a message from another process does reach this subscriber
subprocess.run([sys.executable, "-c", "import lcm; lcm.LCM(%r).publish('PROBE', b'probe')" % URL], check=True)
pump(lc, 0.5)
print(json.dumps({"results": results, "control": [c for c in seen if c == "PROBE"]}))
"""


def _bad_contracts(tmp_path):
    base = yaml.safe_load(HOLOSOMA_CONTRACT.read_text())

    def write(name, edit):
        data = yaml.safe_load(HOLOSOMA_CONTRACT.read_text())
        edit(data)
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return str(path)

    knee = base["joint_names"][3]
    renamed = "left_knee_jnt"
    return [
        ("/nonexistent.yaml", ["configuration error", "--policy", "/nonexistent.yaml", "file not found"]),
        (write("kp_changed", lambda d: d["kp"].__setitem__(3, 120.0)),
         [f"joint '{knee}': contract kp 120 != robot kp 99.098", "kp_changed.yaml"]),
        (write("joint_renamed", lambda d: d["joint_names"].__setitem__(3, renamed)),
         [f"joint '{renamed}' is not a joint of robot 'g1_29dof'", "joint_renamed.yaml"]),
        (write("obs_dim", lambda d: d["onnx"]["input"].__setitem__("shape", [1, 101])),
         ["= 100 != input 'actor_obs' shape[1] 101", "obs_dim.yaml"]),
        # consistent with itself (98 = 100 - gait_phase_sin) but not with the network
        (write("onnx_dim", lambda d: (d["observation"]["terms"].pop(), d["onnx"]["input"].__setitem__("shape", [1, 98]))),
         ["ONNX input 'actor_obs' shape [1, 100] != contract [1, 98]", "onnx_dim.yaml"]),
    ]


def test_runtime_refuses_bad_policy_with_exit_2_and_publishes_nothing(tmp_path):
    _skip_unless_namespaces()
    cases = _bad_contracts(tmp_path)
    out = run_driver(tmp_path, "refusal", REFUSAL_DRIVER, {"policies": [p for p, _ in cases]})
    assert out["control"] == ["PROBE"], "the subscriber cannot see other processes: the check would prove nothing"
    for (policy, expected), result in zip(cases, out["results"]):
        assert result["rc"] == 2, f"{policy}: exit {result['rc']}\n{result['stderr']}"
        for text in expected:
            assert text in result["stderr"], f"{policy}: {text!r} not in:\n{result['stderr']}"
        assert result["messages"] == [], f"{policy}: published {result['messages']}"


# ----------------------------------------------------------------------------- (b) the Controller in process

@pytest.fixture
def controller():
    rt = pytest.importorskip("handoff_tools._runtime", reason="C++ bindings not built (make build)")
    robot = rt.RobotConfig.load(str(ROBOT_YAML))
    contract = rt.PolicyContract.load(str(HOLOSOMA_CONTRACT))
    config = rt.RuntimeFile.load(str(RUNTIME_YAML)).controller
    c = rt.Controller()
    c.configure(robot, contract, config)
    c.activate(0)
    state = rt.RobotState(robot.num_joints)
    state.imu_quat_wxyz = [1.0, 0.0, 0.0, 0.0]
    state.imu_accel = [0.0, 0.0, 9.81]
    state.q = robot.default_pose
    return rt, c, state, config


PERIOD_NS = 2_000_000
HOLD = [0.0, 0.0, 0.0, 0.76, 0.097, 0.214, -0.024, 0.097, -0.214, -0.024]


def _tick(c, state, k, state_time_ns=None):
    state.time_ns = k * PERIOD_NS if state_time_ns is None else state_time_ns
    state.tick = k
    return c.update(k * PERIOD_NS, PERIOD_NS, state)


def test_controller_rejects_non_finite_and_clamps_out_of_range_commands(controller):
    rt, c, state, _ = controller
    good = [0.4, -0.1, 0.2] + HOLD[3:]
    assert c.set_command(good, 0) == rt.CommandStatus.ACCEPTED
    _tick(c, state, 1)
    np.testing.assert_allclose(c.telemetry.command, good)
    for k, bad in enumerate([[math.nan] + good[1:], good[:5] + [math.inf] + good[6:], [-math.inf] * 10], start=1):
        assert c.set_command(bad, k * PERIOD_NS) == rt.CommandStatus.REJECTED
        assert c.command_stats.rejected == k
        _tick(c, state, 1 + k)
        np.testing.assert_allclose(c.telemetry.command, good, err_msg="the previous command must stay")
        assert np.all(np.isfinite(c.telemetry.command))
    assert c.command_stats.accepted == 1 and c.command_stats.clamped == 0

    wild = [5.0, -3.0, 2.0, 0.1, 1.0, -1.0, 0.7, -0.9, 0.9, -5.0]
    assert c.set_command(wild, 5 * PERIOD_NS) == rt.CommandStatus.CLAMPED
    assert c.command_stats.clamped == 1 and c.command_stats.rejected == 3
    _tick(c, state, 5)
    np.testing.assert_allclose(c.telemetry.command, [1.0, -1.0, 1.0, 0.3, 0.6, -0.6, 0.6, -0.6, 0.6, -0.6])
    assert c.mode == rt.SafetyMode.PASSIVE   # bad commands are not a safety event


def test_stale_state_damps_with_reason_and_no_stiffness(controller):
    rt, c, state, config = controller
    c.request("start", 0)
    k = 0
    while c.mode != rt.SafetyMode.POLICY:       # stand-up (2 s) on a perfect standing state
        k += 1
        _tick(c, state, k)
        assert k < 2000, f"never reached POLICY (mode {c.mode})"
    for _ in range(20):                         # some policy ticks on a fresh state
        k += 1
        out = _tick(c, state, k)
    assert c.mode == rt.SafetyMode.POLICY and np.all(np.asarray(out.kp) > 0)
    c.pop_events()

    frozen = state.time_ns                       # the link stops: time_ns no longer advances
    timeout_ticks = int(config_state_timeout(config) * 1e9 / PERIOD_NS)
    for i in range(timeout_ticks + 5):
        k += 1
        out = _tick(c, state, k, state_time_ns=frozen)
        if c.mode == rt.SafetyMode.DAMP:
            break
    assert c.mode == rt.SafetyMode.DAMP, "a frozen state must damp"
    assert i >= timeout_ticks - 1, f"damped after {i} ticks, before the {timeout_ticks}-tick timeout"
    events = c.pop_events()
    assert [(e.from_mode, e.to_mode) for e in events] == [(rt.SafetyMode.POLICY, rt.SafetyMode.DAMP)]
    assert "stale" in events[0].reason, events[0].reason
    # nothing violent: no stiffness, no feed-forward, zero velocity targets, damping only
    for _ in range(3):
        np.testing.assert_array_equal(out.kp, 0.0)
        np.testing.assert_array_equal(out.tau_ff, 0.0)
        np.testing.assert_array_equal(out.dq, 0.0)
        assert np.all(np.asarray(out.kd) > 0)
        k += 1
        out = _tick(c, state, k, state_time_ns=frozen)
    assert c.mode == rt.SafetyMode.DAMP
    # and it stays damped when fresh states come back: recovery needs the operator
    k += 1
    _tick(c, state, k)
    assert c.mode == rt.SafetyMode.DAMP


def config_state_timeout(config) -> float:
    """The runtime YAML's controller.safety.state_timeout_s (not exposed by the bindings)."""
    data = yaml.safe_load(RUNTIME_YAML.read_text())
    return float(data["controller"]["safety"]["state_timeout_s"])


# ----------------------------------------------------------------------------- (c) over LCM, lockstep

LCM_DRIVER = """
default_q = args["default_q"]
lc = lcm.LCM(URL)
replies, telemetry = {}, {}
lc.subscribe("HANDOFF_JOINT_COMMAND", lambda c, d: replies.setdefault(T.joint_command_t.decode(d).tick, True))
def on_telemetry(c, d):
    m = T.tick_telemetry_t.decode(d)
    telemetry[m.tick] = {"mode": m.mode, "command": list(m.command), "rejected": m.commands_rejected,
                         "clamped": m.commands_clamped}
lc.subscribe("HANDOFF_TELEMETRY", on_telemetry)

def state(tick, n=29, q=None):
    m = T.robot_state_t()
    m.utime, m.tick, m.sim_time = tick * 2000, tick, tick * 0.002
    m.imu_quat, m.imu_gyro, m.imu_accel = [1.0, 0, 0, 0], [0.0] * 3, [0.0, 0.0, 9.81]
    m.num_joints = n
    m.q = list(q if q is not None else default_q[:n])
    m.dq, m.tau = [0.0] * n, [0.0] * n
    m.base_pos, m.base_lin_vel = [0.0, 0.0, 0.76], [0.0] * 3
    return m.encode()

def command(values, seq):
    m = T.command_t()
    m.utime, m.seq, m.values = 0, seq, list(values)
    return m.encode()

def operator(request):
    m = T.operator_t()
    m.utime, m.seq, m.request, m.args = 0, 1, request, [0.0] * 6
    return m.encode()

err_path = args["stderr"]
with open(err_path, "w") as err:
    proc = subprocess.Popen([RUNTIME, "--config", RUNTIME_YAML, "--lockstep", "--auto-start"], stderr=err,
                            stdout=err)

def step(tick, wait=10.0):
    # publish the state until its reply arrives (the runtime may still be subscribing)
    end = time.monotonic() + wait
    while tick not in replies and time.monotonic() < end and proc.poll() is None:
        lc.publish("HANDOFF_ROBOT_STATE", state(tick))
        pump(lc, 0.3 if tick == 0 else 0.05)
    pump(lc, 0.05)
    return tick in replies

alive = {}
assert step(0), "no reply to the first state"
valid = state(1000)
bad_state_nan = state(1000, q=[math.nan] + default_q[1:])
forged = bytearray(valid)
count_at = 8 + 8 + 8 + 8 + 4 * 8 + 3 * 8 + 3 * 8
forged[count_at:count_at + 4] = (0x7fffffff).to_bytes(4, "big")
garbage = {
    "HANDOFF_COMMAND": [b"\\x00garbage", command([0.1] * 10, 1)[:-8], b""],
    "HANDOFF_OPERATOR": [b"\\xff" * 40, operator("start")[:-3]],
    "HANDOFF_ROBOT_STATE": [b"\\x01\\x02", valid[:60], bytes(forged), state(1000, n=23), bad_state_nan],
}
sent = 0
for channel, payloads in garbage.items():
    for payload in payloads:
        lc.publish(channel, payload)
        sent += 1
lc.publish("HANDOFF_OPERATOR", operator("fly"))
alive["after_garbage"] = step(1)

hold = args["hold"]
lc.publish("HANDOFF_COMMAND", command([0.3, 0.0, 0.0] + hold[3:], 2))
alive["after_good_command"] = step(2)
lc.publish("HANDOFF_COMMAND", command([math.nan] + [0.0] * 9, 3))
alive["after_nan_command"] = step(3)
lc.publish("HANDOFF_COMMAND", command([0.3, math.inf] + hold[2:], 4))
alive["after_inf_command"] = step(4)
lc.publish("HANDOFF_COMMAND", command([5.0, 0.0, 0.0] + hold[3:], 5))
alive["after_wild_command"] = step(5)
running = proc.poll() is None
proc.send_signal(signal.SIGTERM)
try:
    rc = proc.wait(timeout=10)
except subprocess.TimeoutExpired:
    proc.kill()
    rc = proc.wait()
print(json.dumps({"alive": alive, "running": running, "rc": rc, "sent_garbage": sent,
                  "replied": sorted(replies), "telemetry": {str(k): v for k, v in telemetry.items()},
                  "stderr": open(err_path).read()}))
"""


def test_runtime_survives_malformed_lcm_traffic_and_counts_it(tmp_path, robot):
    _skip_unless_namespaces()
    from handoff_tools.policy.contract import load_contract

    hold = list(load_contract(HOLOSOMA_CONTRACT).command.hold)
    out = run_driver(tmp_path, "lcm_bad_input", LCM_DRIVER,
                     {"default_q": list(robot.default_pose), "hold": hold, "stderr": str(tmp_path / "runtime.err")})
    err = out["stderr"]
    assert out["running"], f"the runtime died:\n{err}"
    assert all(out["alive"].values()), f"the runtime stopped answering states: {out['alive']}\n{err}"
    assert out["rc"] == 0, f"exit {out['rc']} on SIGTERM\n{err}"
    assert 1000 not in out["replied"], "a malformed/invalid robot state was answered"
    assert set(range(6)) <= set(out["replied"])

    tel = {int(k): v for k, v in out["telemetry"].items()}
    # commands act at the latest state in lockstep without --lockstep-command: the one
    # published before state k shows in tick k's telemetry
    assert tel[2]["command"][0] == pytest.approx(0.3)
    assert tel[3]["command"][0] == pytest.approx(0.3), "NaN command: the previous command must stay"
    assert tel[4]["command"][:2] == pytest.approx([0.3, 0.0]), "Inf command: the previous command must stay"
    assert tel[5]["command"][0] == pytest.approx(1.0), "out-of-range vx is clamped to the contract's range"
    assert all(math.isfinite(v) for t in tel.values() for v in t["command"])
    assert tel[5]["rejected"] == 2 and tel[5]["clamped"] == 1, tel[5]
    assert tel[2]["rejected"] == 0 and tel[3]["rejected"] == 1
    assert all(t["mode"] == 1 for k, t in tel.items() if 1 <= k <= 5), "garbage must not fault the stand-up"

    for expected in ["dropped a message on HANDOFF_COMMAND: malformed",
                     "dropped a message on HANDOFF_OPERATOR: malformed",
                     "dropped a message on HANDOFF_ROBOT_STATE: malformed",
                     "dropped a message on HANDOFF_ROBOT_STATE: size mismatch",
                     "dropped a message on HANDOFF_ROBOT_STATE: non-finite value",
                     "ignored unknown operator request 'fly'"]:
        assert expected in err, f"{expected!r} not in stderr:\n{err}"
    # the shutdown summary counts every drop
    assert f"({out['sent_garbage']} dropped" in err, err


@pytest.mark.parametrize("options, message", [
    ({"command_text": "1e308,0,0"}, "--command: vx = 1e+308 is outside the policy's range"),
    ({"command_text": "0,0,0,0.76,0.1,0.2,0.0,0.1,-0.2,9"}, "--command: pRz = 9 is outside"),
    ({"physics_hz": 5}, "--physics-hz: expected 100..10000 Hz"),
    ({"report_path": "/proc/no/such/report.json"}, "--report /proc/no/such/report.json: cannot create"),
    ({"log_path": "/"}, "--log /: is a directory"),
])
def test_sim_refuses_bad_options_before_anything_starts(options, message):
    """Checked in `prepare`, before a process is launched: a long run is not lost at its end."""
    from handoff_tools.sim.run import SimError, SimOptions, prepare

    with pytest.raises(SimError) as info:
        prepare(SimOptions(policy="holosoma-g1-wbc", duration_s=1.0, **options))
    assert message in str(info.value)


def test_sim_schedule_outside_the_ranges_is_refused(tmp_path):
    from handoff_tools.sim.run import SimError, SimOptions, prepare

    schedule = tmp_path / "s.yaml"
    schedule.write_text("- {t: 0.0, command: [0, 0, 0]}\n- {t: 1.0, command: [0, 0, 7.5]}\n")
    with pytest.raises(SimError, match="--schedule: wz = 7.5 is outside"):
        prepare(SimOptions(policy="holosoma-g1-wbc", duration_s=1.0, command_text=None, schedule_path=str(schedule)))
