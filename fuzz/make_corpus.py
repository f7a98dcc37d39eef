"""Writes the seed corpus in fuzz/corpus (valid messages of every decoded type), so the
fuzzers start from real encodings: `.venv/bin/python fuzz/make_corpus.py`."""
import math
import struct
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
from handoff_tools.lcm_types import handoff_lcm  # noqa: E402

T = handoff_lcm()
out = ROOT / "fuzz" / "corpus"
(out / "lcm").mkdir(parents=True, exist_ok=True)
(out / "lowstate").mkdir(parents=True, exist_ok=True)
N = 29


def write(kind, name, data):
    (out / "lcm" / f"{kind}_{name}").write_bytes(bytes([kind]) + data)


c = T.command_t(); c.utime, c.seq, c.values = 1, 2, [0.3, 0, 0, 0.76, 0.1, 0.2, 0, 0.1, -0.2, 0]
write(0, "command", c.encode())
c.values = [math.nan] + [0.0] * 9
write(0, "command_nan", c.encode())
for req in ("start", "estop", "push"):
    o = T.operator_t(); o.utime, o.seq, o.request, o.args = 1, 1, req, [0.0] * 6
    write(1, f"operator_{req}", o.encode())
s = T.robot_state_t()
s.utime, s.tick, s.sim_time = 2000, 1, 0.002
s.imu_quat, s.imu_gyro, s.imu_accel = [1.0, 0, 0, 0], [0.0] * 3, [0, 0, 9.81]
s.num_joints = N
s.q, s.dq, s.tau = [0.1] * N, [0.0] * N, [0.0] * N
s.base_pos, s.base_lin_vel = [0, 0, 0.76], [0.0] * 3
write(2, "robot_state", s.encode())
j = T.joint_command_t()
j.utime, j.tick, j.num_joints = 1, 1, N
j.q, j.dq, j.kp, j.kd, j.tau_ff = [0.1] * N, [0.0] * N, [50.0] * N, [2.0] * N, [0.0] * N
write(3, "joint_command", j.encode())
t = T.tick_telemetry_t()
t.utime, t.tick, t.mode, t.policy_ran, t.command = 1, 1, 2, True, [0.0] * 10
t.num_actions, t.action, t.joint_target = N, [0.0] * N, [0.0] * N
t.num_obs, t.observation = 4, [0.0] * 4
t.cop_gate, t.cop_corrected, t.cop_h, t.cop_h_pred_raw, t.cop_h_pred = 0, False, 0.0, 0.0, 0.0
t.obs_us = t.policy_us = t.tick_us = 1.0
t.overruns = t.commands_rejected = t.commands_clamped = 0
write(4, "telemetry", t.encode())
e = T.safety_event_t(); e.utime, e.tick, e.from_mode, e.to_mode, e.reason = 1, 1, "POLICY", "DAMP", "tilt"
write(5, "safety_event", e.encode())

# LowState_ (2092 bytes, packed like the robot's struct); flag byte 2 = fix up the CRC.
imu = struct.pack("<13fh2x", 1, 0, 0, 0, 0.1, 0.2, 0.3, 0, 0, 9.81, 0, 0, 0, 30)
motors = b"".join(struct.pack("<B3x4f2hf2II4I", 1, 0.1 * i, 0, 0, 0, 30, 31, 24.0, 0, 0, 0, 0, 0, 0, 0)
                  for i in range(35))
remote = bytes([0, 0, 0x02, 0x01] + [0] * 36)
lowstate = struct.pack("<2IBB2xI", 0, 0, 0, 5, 7) + imu + motors + remote + struct.pack("<4II", 0, 0, 0, 0, 0)
assert len(lowstate) == 2092
(out / "lowstate" / "lowstate_fixcrc").write_bytes(bytes([2]) + lowstate)
(out / "lowstate" / "lowstate_badcrc").write_bytes(bytes([0]) + lowstate)
cmd = struct.pack("<BB2x", 0, 5) + b"".join(struct.pack("<B3x5fI", 1, 0.1, 0, 0, 50, 2, 0) for _ in range(35))
cmd += struct.pack("<4II", 3, 0, 0, 0, 0)
assert len(cmd) == 1004
(out / "lowstate" / "lowcmd_fixcrc").write_bytes(bytes([3]) + cmd)
print(f"seeds in {out}")
