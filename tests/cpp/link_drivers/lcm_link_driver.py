"""Drives handoff-runtime over real LCM (inside the test's private network namespace) as
hostile peers would: two planners, a flooder, a replayed operator request, re-sent,
replayed and backwards robot states. Prints one JSON line; test_link_processes.cpp judges.

  python lcm_link_driver.py lockstep|free RUNTIME CONFIG STDERR_PATH
"""
import json
import subprocess
import sys
import time

import lcm

from handoff_tools.lcm_types import handoff_lcm

T = handoff_lcm()
mode, runtime, config, err_path = sys.argv[1:5]
lc = lcm.LCM("udpm://239.255.76.67:7667?ttl=0")
replies, telemetry, events = {}, {}, []


def on_reply(c, d):
    tick = T.joint_command_t.decode(d).tick
    replies[tick] = replies.get(tick, 0) + 1


lc.subscribe("HANDOFF_JOINT_COMMAND", on_reply)


def on_telemetry(c, d):
    m = T.tick_telemetry_t.decode(d)
    telemetry["last"] = {"tick": m.tick, "mode": m.mode, "vx": m.command[0], "other": m.commands_other_source,
                         "order": m.commands_out_of_order, "rate": m.commands_rate_limited,
                         "operator_refused": m.operator_refused, "states_refused": m.states_refused}


lc.subscribe("HANDOFF_TELEMETRY", on_telemetry)
lc.subscribe("HANDOFF_SAFETY_EVENT", lambda c, d: events.append(
    (lambda m: {"from": m.from_mode, "to": m.to_mode, "reason": m.reason})(T.safety_event_t.decode(d))))

DEFAULT_Q = [-0.312, 0.0, 0.0, 0.669, -0.363, 0.0, -0.312, 0.0, 0.0, 0.669, -0.363, 0.0, 0.0, 0.0, 0.0,
             0.2, 0.2, 0.0, 0.6, 0.0, 0.0, 0.0, 0.2, -0.2, 0.0, 0.6, 0.0, 0.0, 0.0]


def state(tick, utime=None):
    m = T.robot_state_t()
    m.utime, m.tick, m.sim_time = tick * 2000 if utime is None else utime, tick, tick * 0.002
    m.imu_quat, m.imu_gyro, m.imu_accel = [1.0, 0, 0, 0], [0.0] * 3, [0.0, 0.0, 9.81]
    m.num_joints = 29
    m.q, m.dq, m.tau = list(DEFAULT_Q), [0.0] * 29, [0.0] * 29
    m.base_pos, m.base_lin_vel = [0.0, 0.0, 0.76], [0.0] * 3
    return m.encode()


def command(vx, seq, source, utime):
    m = T.command_t()
    m.utime, m.seq, m.source = utime, seq, source
    m.values = [vx, 0.0, 0.0, 0.76, 0.25, 0.2, 0.1, 0.25, -0.2, 0.1]
    lc.publish("HANDOFF_COMMAND", m.encode())


def operator(request, seq, utime, source=0):
    m = T.operator_t()
    m.utime, m.seq, m.request, m.args, m.source = utime, seq, request, [0.0] * 6, source
    lc.publish("HANDOFF_OPERATOR", m.encode())


def pump(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        lc.handle_timeout(5)


err = open(err_path, "w")
argv = [runtime, "--config", config, "--auto-start"] + (["--lockstep"] if mode == "lockstep" else [])
proc = subprocess.Popen(argv, stdout=err, stderr=err)
out = {}


def step(tick, wait=10.0):
    end = time.monotonic() + wait
    while tick not in replies and time.monotonic() < end and proc.poll() is None:
        lc.publish("HANDOFF_ROBOT_STATE", state(tick))
        pump(0.3 if tick == 0 else 0.02)
    return tick in replies


if mode == "lockstep":
    out["first"] = step(0)
    tick = 0
    seq = 0
    # Two planners at the same rate, opposite signs; a third floods.
    for k in range(1, 60):
        seq += 1
        command(0.3, seq, 1, k * 2000)
        command(-0.3, seq, 2, k * 2000)
        if k == 30:
            for j in range(500):
                command(-0.5, 100000 + j, 3, k * 2000)
        tick = k
        step(tick)
    pump(0.1)
    out["two_planners"] = dict(telemetry["last"])
    # Planner 1 replays an old seq: refused.
    command(-0.3, 5, 1, tick * 2000)
    tick += 1
    step(tick)
    pump(0.05)
    out["replayed_seq"] = dict(telemetry["last"])
    # A re-sent state (the bridge waiting for its answer) is answered again, not faulted.
    before = replies.get(tick, 0)
    lc.publish("HANDOFF_ROBOT_STATE", state(tick))
    pump(0.2)
    out["resend_answered"] = replies.get(tick, 0) > before
    # A replayed operator request (stamped 10 s before the robot's clock): refused.
    operator("damp", 1000, tick * 2000 - 10_000_000)
    tick += 1
    step(tick)
    pump(0.05)
    out["after_stale_operator"] = dict(telemetry["last"])
    # A fresh one is taken; the same seq again is not.
    operator("estop", 1001, tick * 2000)
    tick += 1
    step(tick)
    operator("reset", 1001, tick * 2000)
    tick += 1
    step(tick)
    pump(0.05)
    out["after_replayed_reset"] = dict(telemetry["last"])
    operator("reset", 1002, tick * 2000)
    tick += 1
    step(tick)
    pump(0.05)
    out["after_reset"] = dict(telemetry["last"])
    operator("start", 1003, tick * 2000)
    for _ in range(5):
        tick += 1
        step(tick)
    # A state older than the newest: a backwards tick is a link fault.
    lc.publish("HANDOFF_ROBOT_STATE", state(tick - 40))
    pump(0.1)
    tick += 1
    step(tick)
    pump(0.1)
    out["after_backwards"] = dict(telemetry["last"])
else:
    # Free-running: fresh states at 500 Hz until the runtime answers and 0.5 s more,
    # then the same state replayed.
    t0 = time.monotonic()
    tick = 0
    answered_at = None
    while answered_at is None or time.monotonic() - answered_at < 0.5:
        if answered_at is None and "last" in telemetry:
            answered_at = time.monotonic()
        if time.monotonic() - t0 > 20:
            break
        # Stamped with the real elapsed time: the sender's clock keeps pace.
        lc.publish("HANDOFF_ROBOT_STATE", state(tick, int((time.monotonic() - t0) * 1e6)))
        tick += 1
        pump(0.002)
    out["before_replay"] = dict(telemetry.get("last", {}))
    t1 = time.monotonic()
    replayed = state(tick - 1, int((t1 - t0) * 1e6))
    while time.monotonic() - t1 < 0.5:
        lc.publish("HANDOFF_ROBOT_STATE", replayed)
        pump(0.002)
    pump(0.1)
    out["after_replay"] = dict(telemetry.get("last", {}))

out["running"] = proc.poll() is None
proc.terminate()
try:
    out["rc"] = proc.wait(timeout=10)
except subprocess.TimeoutExpired:
    proc.kill()
    out["rc"] = proc.wait()
err.close()
out["events"] = events
print("RESULT " + json.dumps(out))
