"""Sim in the loop over LCM, lockstep, through the real CLI (`handoff sim`).

The test makes a private user+network namespace itself (`unshare -rn`: only `lo`, with
a multicast route) and runs `handoff sim --netns inside` and a recorder in it, so all
udpm traffic of these runs stays off the host network.
Each run: lcm-logger + handoff-sim-bridge (MuJoCo, --lockstep) + handoff-runtime
(--lockstep --lockstep-command) + the CLI as the synchronous planner; 2 s of stand-up
on the band, then the holosoma walker under vx = 0.5 m/s for 4 s of policy time.

1. The walker walks: it does not fall, realizes mean vx > 0.2 m/s with small |vy|
   and covers > 0.5 m (from the run report, and cross-checked against the raw log).
2. Lockstep is deterministic end to end: two runs give bit-identical logs, channel by
   channel, message by message, in order, with exactly two allowances:
     * tick_telemetry_t's obs_us / policy_us / tick_us are wall-clock measurements of
       the controller; they are zeroed in both logs before comparing (the message is
       re-encoded, every other field stays as logged);
     * the shutdown tail. A lockstep run ends on the CLI's own operator damp at a
       chosen tick, so every message up to the signals is determined; after it the
       processes are stopped with signals at wall-clock moments, so one run may have
       published at most ONE more (damped) message per channel than the other.
     Order is compared within each channel, not across channels: different processes
     publish them, so e.g. the bridge's next state can overtake the runtime's
     telemetry of the previous tick in the log.
   The logs compared are recorded by this test's own subscriber (unbounded LCM
   queue, 4 MB socket buffer) in the same private namespace as the run: lcm-logger
   (the CLI's --log) subscribes with LCM's default 30-message queue, so on a loaded
   2-core machine its dispatch thread falls behind and LCM silently drops messages
   from its log (seen as missing robot-state ticks). The recorder log is checked for
   consecutive ticks, so a loss there fails loudly instead of passing as a "difference".
"""

import json
import os
import shlex
import subprocess
import sys
from collections import defaultdict

import pytest

from conftest import REPO_ROOT, skip_unless_sim_available

# Two runs whose logs must match bit for bit, with wall-clock timeouts around them: alone.
pytestmark = pytest.mark.serial

RUNTIME = REPO_ROOT / "build" / "release" / "runtime" / "handoff-runtime"
BRIDGE = REPO_ROOT / "build" / "release" / "runtime" / "handoff-sim-bridge"
POLICY_SECONDS = 4.0
TIMING_FIELDS = ("obs_us", "policy_us", "tick_us")


def _skip_unless_available():
    skip_unless_sim_available(RUNTIME, BRIDGE)


def _types():
    from handoff_tools.lcm_types import handoff_lcm
    return handoff_lcm()


def read_log(path):
    """[(channel, bytes)] in log order, telemetry timing fields zeroed."""
    import lcm

    telemetry = _types().tick_telemetry_t
    events = []
    for event in lcm.EventLog(str(path), "r"):
        data = event.data
        if event.channel == "HANDOFF_TELEMETRY":
            msg = telemetry.decode(data)
            for name in TIMING_FIELDS:
                setattr(msg, name, 0.0)
            data = msg.encode()
        events.append((event.channel, bytes(data)))
    return events


def state_ticks(events):
    decode = _types().robot_state_t.decode
    return [decode(d).tick for c, d in events if c == "HANDOFF_ROBOT_STATE"]


def logger_gaps(events):
    """Robot-state ticks missing from a lockstep log (the bridge sends them consecutively)."""
    ticks = state_ticks(events)
    return [t for a, b in zip(ticks, ticks[1:]) for t in range(a + 1, b)]


RECORDER = r"""
import signal, sys, lcm
url, path, ready = sys.argv[1:4]
lc = lcm.LCM(url)
log = lcm.EventLog(path, "w", overwrite=True)
stop = []
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
def on_message(channel, data):
    log.write_event(0, channel, data)     # receive time zeroed: only content is compared
lc.subscribe(".*", on_message).set_queue_capacity(0)   # 0 = unbounded, never drops
open(ready, "w").close()
while not stop:
    try:
        lc.handle_timeout(50)
    except OSError:          # select() interrupted by our SIGTERM; a real failure shows as
        break                # missing messages, which the test checks
while lc.handle_timeout(0) > 0:
    pass
log.close()
"""


def run_sim(tmp_path, name):
    """One `handoff sim --lockstep` inside a private namespace, with the recorder beside it."""
    log, report, record = tmp_path / f"{name}.lcmlog", tmp_path / f"{name}.json", tmp_path / f"{name}.rec.lcmlog"
    recorder, ready = tmp_path / "recorder.py", tmp_path / f"{name}.ready"
    recorder.write_text(RECORDER)
    url = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
    sim = [sys.executable, "-m", "handoff_tools.cli", "sim", "--policy", "holosoma-g1-walk",
           "--duration", str(POLICY_SECONDS), "--command", "0.5,0,0", "--lockstep",
           "--report", str(report), "--log", str(log), "--netns", "inside"]
    script = "\n".join([
        "ip link set lo up && ip link set lo multicast on && ip route add 239.0.0.0/8 dev lo || exit 97",
        f"{shlex.join([sys.executable, str(recorder), url, str(record), str(ready)])} &",
        "REC=$!",
        f"for i in $(seq 200); do [ -f {shlex.quote(str(ready))} ] && break; sleep 0.05; done",
        f"{shlex.join(sim)}",
        "RC=$?",
        "kill -TERM $REC; wait $REC || RC=98",
        "exit $RC",
    ])
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
    result = subprocess.run(["unshare", "-rn", "sh", "-c", script], capture_output=True, text=True,
                            cwd=REPO_ROOT, env=env, timeout=180)
    assert result.returncode == 0, f"handoff sim failed ({result.returncode}):\n{result.stdout}\n{result.stderr}"
    assert "[sim] policy active" in result.stdout, result.stdout
    events = read_log(record)
    gaps = logger_gaps(events)
    assert not gaps, f"the recorder lost robot states {gaps[:10]} ({len(gaps)} in all)"
    return events, json.loads(report.read_text()), result.stdout


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    _skip_unless_available()
    tmp_path = tmp_path_factory.mktemp("sim_in_loop")
    return run_sim(tmp_path, "a"), run_sim(tmp_path, "b")


def test_walker_walks_forward_without_falling(two_runs):
    events, report, stdout = two_runs[0]
    assert report["policy_started"], stdout
    assert report["duration_s"] >= POLICY_SECONDS - 0.05
    assert not report["fell"], stdout
    vx, vy, wz = report["mean_velocity_body"]
    assert vx > 0.2, f"mean vx {vx:.3f} m/s under a 0.5 m/s command\n{stdout}"
    assert abs(vy) < 0.15, f"mean vy {vy:.3f} m/s under a pure-vx command\n{stdout}"
    assert report["distance_xy"] > 0.5, stdout
    assert [e["to"] for e in report["safety_events"]][:2] == ["STAND_UP", "POLICY"]

    # Independent of the report code: ground truth straight from the log.
    from handoff_tools.run_protocol import POLICY_MODE

    t = _types()
    policy_ticks = [m.tick for m in (t.tick_telemetry_t.decode(d) for c, d in events if c == "HANDOFF_TELEMETRY")
                    if m.mode == POLICY_MODE]
    assert policy_ticks, "the runtime never reported POLICY mode"
    states = [t.robot_state_t.decode(d) for c, d in events if c == "HANDOFF_ROBOT_STATE"]
    walking = [s for s in states if s.tick >= policy_ticks[0]]
    assert walking[-1].sim_time - walking[0].sim_time >= POLICY_SECONDS - 0.05
    dx = walking[-1].base_pos[0] - walking[0].base_pos[0]
    dy = walking[-1].base_pos[1] - walking[0].base_pos[1]
    assert dx > 0.5 and abs(dy) < 0.5 * dx, (dx, dy)
    assert min(s.base_pos[2] for s in walking) > 0.5, "the pelvis dropped: the robot fell"
    # no safety transition after stand-up -> policy other than the planned end: the CLI's
    # operator damp (lockstep) or the runtime's shutdown damping
    assert all(e["reason"] in ("operator damp",) or e["reason"].startswith("shutdown")
               for e in report["safety_events"][2:]), report["safety_events"]
    assert len(policy_ticks) >= int(POLICY_SECONDS * 500) - 5


def _by_channel(events):
    out = defaultdict(list)
    for channel, data in events:
        out[channel].append(data)
    return out


def test_two_lockstep_runs_give_bit_identical_logs(two_runs):
    (a, _, _), (b, _, _) = two_runs
    ticks_a, ticks_b = state_ticks(a), state_ticks(b)
    shared_tick = min(ticks_a[-1], ticks_b[-1])
    assert shared_tick >= int((2.0 + POLICY_SECONDS) * 500), shared_tick   # stand-up + policy phase
    assert abs(ticks_a[-1] - ticks_b[-1]) <= 1, (ticks_a[-1], ticks_b[-1])

    # Per channel, in order: the interleaving ACROSS channels is not compared, since
    # different processes publish them (the bridge's next state can overtake the
    # runtime's telemetry of the previous tick in a log).
    ca, cb = _by_channel(a), _by_channel(b)
    assert sorted(ca) == sorted(cb)
    for channel in ca:
        x, y = ca[channel], cb[channel]
        n = min(len(x), len(y))
        first = next((i for i in range(n) if x[i] != y[i]), None)
        assert first is None, f"{channel}: message {first} of {len(x)} / {len(y)} differs between the runs"
        # the shutdown tail: at most one extra message at the end of one run
        assert abs(len(x) - len(y)) <= 1, (
            f"{channel}: {len(x)} vs {len(y)} messages: more than the one-reply shutdown tail")
    # the comparison covered the interesting traffic
    for channel in ("HANDOFF_ROBOT_STATE", "HANDOFF_JOINT_COMMAND", "HANDOFF_TELEMETRY"):
        assert min(len(ca[channel]), len(cb[channel])) >= shared_tick, (channel, len(ca[channel]))
    # The planner stops first; the runtime's shutdown then answers up to 10 more states
    # with damping without waiting for commands (kShutdownDampingTicks in app/main.cpp).
    assert min(len(ca["HANDOFF_COMMAND"]), len(cb["HANDOFF_COMMAND"])) >= shared_tick - 11
    # start, band_off and the closing damp (lockstep ends on a damp of its own)
    assert len(ca["HANDOFF_SAFETY_EVENT"]) >= 3 and len(ca["HANDOFF_OPERATOR"]) == 3


def test_two_lockstep_runs_give_identical_reports(two_runs):
    """The run ends on the tick of the CLI's own damp, so the reports' windows agree to the tick:
    the same start, duration and safety events. The figures computed from the CLI's own log
    agree too (a state lost by that UDP subscriber on a loaded machine would move them by less
    than the tolerance)."""
    (_, ra, _), (_, rb, _) = two_runs
    for key in ("policy_started", "policy_start_t", "duration_s", "safety_events", "fell"):
        assert ra[key] == rb[key], key
    assert ra["mean_velocity_body"] == pytest.approx(rb["mean_velocity_body"], abs=2e-3)
    assert ra["distance_xy"] == pytest.approx(rb["distance_xy"], abs=2e-3)
