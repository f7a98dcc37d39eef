"""Byte compatibility of handoff-runtime's DDS link with an independent unitree_hg peer.

The peer is PyPI `cyclonedds` (11.0.1, its own libddsc) with the message types written
here as IDL dataclasses from the published layout, and the CRC computed here in a
different formulation (CRC-32/MPEG-2, byte-wise over each word's big-endian bytes)
over bytes packed with `struct`: nothing is shared with the C++ types or CRC.

Every run happens inside a private network namespace (`unshare -rn`) on its loopback,
with the loopback-only Cyclone config (lo, no multicast, peer 127.0.0.1): nothing
touches the host network. The peer side of each scenario is this file run as a
script (`python test_dds_interop.py peer SCENARIO`).
"""


import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
BUILD_DIR = Path(os.environ.get("HANDOFF_BUILD_DIR", REPO_ROOT / "build" / "release"))
RUNTIME = BUILD_DIR / "runtime" / "handoff-runtime"
SIM_DDS_YAML = REPO_ROOT / "config" / "runtime" / "sim_dds.yaml"
LOOPBACK_XML = REPO_ROOT / "runtime" / "transport" / "dds" / "cyclonedds_loopback.xml"
MODE_MACHINE = 5  # config/runtime/sim_dds.yaml
NUM_JOINTS = 29

# --- the CRC, independently -----------------------------------------------------------

def _mpeg2_table():
    table = []
    for byte in range(256):
        crc = byte << 24
        for _ in range(8):
            crc = ((crc << 1) ^ 0x04C11DB7) if crc & 0x80000000 else (crc << 1)
        table.append(crc & 0xFFFFFFFF)
    return table


_TABLE = _mpeg2_table()


def unitree_crc(packed: bytes) -> int:
    """CRC over the little-endian words of `packed`, its last (crc) word excluded."""
    assert len(packed) % 4 == 0
    crc = 0xFFFFFFFF
    for (word,) in struct.iter_unpack("<I", packed[:-4]):
        for byte in word.to_bytes(4, "big"):  # the word's bits MSB first
            crc = ((crc << 8) & 0xFFFFFFFF) ^ _TABLE[((crc >> 24) ^ byte) & 0xFF]
    return crc


# --- the packed C layouts, from the published field list -----------------------------
# MotorCmd_: mode u8 (+3 pad), q dq tau kp kd f32, reserve u32                = 28 bytes
# LowCmd_:   mode_pr mode_machine u8 (+2 pad), motor_cmd[35], reserve u32[4], crc
# IMUState_: quaternion[4] gyroscope[3] accelerometer[3] rpy[3] f32, temperature i16 (+2)
# MotorState_: mode u8 (+3), q dq ddq tau_est f32, temperature i16[2], vol f32,
#              sensor u32[2], motorstate u32, reserve u32[4]                  = 56 bytes
# LowState_: version u32[2], mode_pr mode_machine u8 (+2), tick u32, imu_state,
#            motor_state[35], wireless_remote u8[40], reserve u32[4], crc
MOTOR_CMD = struct.Struct("<B3x5fI")
MOTOR_STATE = struct.Struct("<B3x4f2hf2II4I")
IMU = struct.Struct("<13fh2x")


def pack_lowcmd(mode_pr, mode_machine, motors, reserve, crc) -> bytes:
    out = struct.pack("<BB2x", mode_pr, mode_machine)
    out += b"".join(MOTOR_CMD.pack(*m) for m in motors)
    return out + struct.pack("<4II", *reserve, crc)


def pack_lowstate(version, mode_pr, mode_machine, tick, imu, motors, remote, reserve, crc) -> bytes:
    out = struct.pack("<2IBB2xI", *version, mode_pr, mode_machine, tick)
    out += IMU.pack(*imu)
    out += b"".join(MOTOR_STATE.pack(*m) for m in motors)
    return out + bytes(remote) + struct.pack("<4II", *reserve, crc)


def known_lowcmd_bytes() -> bytes:
    """The vector tests/cpp/test_dds_messages.cpp pins (same values, same CRC)."""
    motors = []
    for i in range(35):
        if i < NUM_JOINTS:
            motors.append((1, 0.1 * i, -0.01 * i, 0.5, 100.0 + i, 2.0, 0))
        else:
            motors.append((0, 0.0, 0.0, 0.0, 0.0, 0.0, 0))
    return pack_lowcmd(0, MODE_MACHINE, motors, (1234, 0, 0, 0), 0)


# Pinned here and in tests/cpp/test_dds_messages.cpp: computed by unitree_crc above.
KNOWN_LOWCMD_CRC = 0xE67292AD


def test_layout_sizes_and_known_crc():
    assert MOTOR_CMD.size == 28 and MOTOR_STATE.size == 56 and IMU.size == 56
    packed = known_lowcmd_bytes()
    assert len(packed) == 1004
    state = pack_lowstate((0, 0), 0, 0, 0, (0.0,) * 13 + (0,), [(0,) + (0.0,) * 4 + (0, 0, 0.0, 0, 0, 0, 0, 0, 0, 0)] * 35,
                          [0] * 40, (0, 0, 0, 0), 0)
    assert len(state) == 2092
    # The formulation itself against the published CRC-32/MPEG-2 check value.
    crc = 0xFFFFFFFF
    for byte in b"123456789":
        crc = ((crc << 8) & 0xFFFFFFFF) ^ _TABLE[((crc >> 24) ^ byte) & 0xFF]
    assert crc == 0x0376E6E7
    assert unitree_crc(known_lowcmd_bytes()) == KNOWN_LOWCMD_CRC


# --- the peer's IDL, as dataclasses ----------------------------------------------------

def _types():
    from cyclonedds.idl import IdlStruct
    import cyclonedds.idl.types as t

    @dataclass
    class MotorCmd_(IdlStruct, typename="unitree_hg.msg.dds_.MotorCmd_"):
        mode: t.uint8
        q: t.float32
        dq: t.float32
        tau: t.float32
        kp: t.float32
        kd: t.float32
        reserve: t.uint32

    @dataclass
    class LowCmd_(IdlStruct, typename="unitree_hg.msg.dds_.LowCmd_"):
        mode_pr: t.uint8
        mode_machine: t.uint8
        motor_cmd: t.array[MotorCmd_, 35]
        reserve: t.array[t.uint32, 4]
        crc: t.uint32

    @dataclass
    class IMUState_(IdlStruct, typename="unitree_hg.msg.dds_.IMUState_"):
        quaternion: t.array[t.float32, 4]
        gyroscope: t.array[t.float32, 3]
        accelerometer: t.array[t.float32, 3]
        rpy: t.array[t.float32, 3]
        temperature: t.int16

    @dataclass
    class MotorState_(IdlStruct, typename="unitree_hg.msg.dds_.MotorState_"):
        mode: t.uint8
        q: t.float32
        dq: t.float32
        ddq: t.float32
        tau_est: t.float32
        temperature: t.array[t.int16, 2]
        vol: t.float32
        sensor: t.array[t.uint32, 2]
        motorstate: t.uint32
        reserve: t.array[t.uint32, 4]

    @dataclass
    class LowState_(IdlStruct, typename="unitree_hg.msg.dds_.LowState_"):
        version: t.array[t.uint32, 2]
        mode_pr: t.uint8
        mode_machine: t.uint8
        tick: t.uint32
        imu_state: IMUState_
        motor_state: t.array[MotorState_, 35]
        wireless_remote: t.array[t.uint8, 40]
        reserve: t.array[t.uint32, 4]
        crc: t.uint32

    return MotorCmd_, LowCmd_, IMUState_, MotorState_, LowState_


def lowcmd_to_bytes(msg) -> bytes:
    motors = [(m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.reserve) for m in msg.motor_cmd]
    return pack_lowcmd(msg.mode_pr, msg.mode_machine, motors, msg.reserve, msg.crc)


def make_lowstate(types, tick, mode_machine, corrupt=False):
    _, _, IMUState_, MotorState_, LowState_ = types
    imu = IMUState_(quaternion=[1.0, 0.0, 0.0, 0.0], gyroscope=[0.0] * 3, accelerometer=[0.0, 0.0, 9.81],
                    rpy=[0.0] * 3, temperature=30)
    motors = [MotorState_(mode=1 if i < NUM_JOINTS else 0, q=0.0, dq=0.0, ddq=0.0, tau_est=0.0,
                          temperature=[30, 30], vol=24.0, sensor=[0, 0], motorstate=0, reserve=[0] * 4)
              for i in range(35)]
    msg = LowState_(version=[0, 0], mode_pr=0, mode_machine=mode_machine, tick=tick, imu_state=imu,
                    motor_state=motors, wireless_remote=[0] * 40, reserve=[0] * 4, crc=0)
    packed = pack_lowstate(msg.version, msg.mode_pr, msg.mode_machine, msg.tick,
                           tuple(imu.quaternion) + tuple(imu.gyroscope) + tuple(imu.accelerometer) +
                           tuple(imu.rpy) + (imu.temperature,),
                           [(m.mode, m.q, m.dq, m.ddq, m.tau_est, *m.temperature, m.vol, *m.sensor, m.motorstate,
                             *m.reserve) for m in motors],
                           msg.wireless_remote, msg.reserve, 0)
    msg.crc = unitree_crc(packed) ^ (1 if corrupt else 0)
    return msg


# --- the peer process ------------------------------------------------------------------

def peer_main(scenario: str) -> int:
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.core import Qos, Policy

    types = _types()
    _, LowCmd_, _, _, LowState_ = types
    dp = DomainParticipant(0)
    state_writer = DataWriter(dp, Topic(dp, "rt/lowstate", LowState_))
    cmd_reader = DataReader(dp, Topic(dp, "rt/lowcmd", LowCmd_),
                            qos=Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(1)))
    if scenario == "second_writer":
        other_controller = DataWriter(dp, Topic(dp, "rt/lowcmd", LowCmd_))  # noqa: F841 (kept alive)
    mode_machine = 6 if scenario == "mismatch" else MODE_MACHINE
    duration = float(os.environ.get("PEER_DURATION", "4"))

    report = {"commands": 0, "crc_ok": 0, "bad": [], "max_kp_before": 0.0, "max_kp_after": -1.0,
              "first_command_s": None}
    start = time.monotonic()
    tick = 0
    corrupt_from = start + 2.5 if scenario == "interop" else float("inf")
    corrupted = 0
    period = 0.002
    next_t = start
    while time.monotonic() - start < duration:
        now = time.monotonic()
        corrupt = now >= corrupt_from and corrupted < 20
        corrupted += corrupt
        state_writer.write(make_lowstate(types, tick, mode_machine, corrupt=corrupt))
        tick += 1
        for msg in cmd_reader.take(N=10):
            if not isinstance(msg, LowCmd_):
                continue
            report["commands"] += 1
            if report["first_command_s"] is None:
                report["first_command_s"] = round(now - start, 3)
            packed = lowcmd_to_bytes(msg)
            assert len(packed) == 1004
            if unitree_crc(packed) == msg.crc:
                report["crc_ok"] += 1
            elif len(report["bad"]) < 5:
                report["bad"].append(f"crc {msg.crc:#x} != {unitree_crc(packed):#x}")
            problems = []
            if msg.mode_machine != MODE_MACHINE or msg.mode_pr != 0:
                problems.append(f"mode_pr {msg.mode_pr} mode_machine {msg.mode_machine}")
            for i in range(NUM_JOINTS, 35):
                if packed[4 + 28 * i: 4 + 28 * (i + 1)] != bytes(28):
                    problems.append(f"slot {i} not zero")
            if any(msg.motor_cmd[i].mode != 1 for i in range(NUM_JOINTS)):
                problems.append("an active slot is disabled")
            if problems and len(report["bad"]) < 5:
                report["bad"].append("; ".join(problems))
            kp = max(msg.motor_cmd[i].kp for i in range(NUM_JOINTS))
            if corrupted == 0:
                report["max_kp_before"] = max(report["max_kp_before"], kp)
            elif time.monotonic() > corrupt_from + 0.3:
                report["max_kp_after"] = max(report["max_kp_after"], kp)
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))
    print("PEER " + json.dumps(report), flush=True)
    return 0


# --- the tests -------------------------------------------------------------------------

def _namespaces_available() -> bool:
    return shutil.which("unshare") is not None and subprocess.run(
        ["unshare", "-rn", "true"], capture_output=True).returncode == 0


needs_namespace = pytest.mark.skipif(not _namespaces_available(), reason="unshare -rn unavailable")
needs_runtime = pytest.mark.skipif(not RUNTIME.is_file(), reason=f"{RUNTIME} not built")


def _have_cyclonedds() -> bool:
    try:
        import cyclonedds  # noqa: F401
    except ImportError:
        return False
    return True


needs_cyclonedds = pytest.mark.skipif(not _have_cyclonedds(), reason="PyPI cyclonedds not installed")


def run_in_namespace(body: str, timeout: float = 40.0) -> str:
    """Runs `body` (sh) inside a fresh user+network namespace; returns its output."""
    script = ("set -u\n"
              "ip link set lo up && ip link set lo multicast on && ip route add 239.0.0.0/8 dev lo || exit 97\n"
              f"cd '{REPO_ROOT}'\n"
              f"export CYCLONEDDS_URI='file://{LOOPBACK_XML}'\n" + body)
    proc = subprocess.run(["unshare", "-rn", "sh", "-c", script], capture_output=True, text=True, timeout=timeout)
    return proc.stdout + proc.stderr


def _peer(scenario: str, duration: float) -> str:
    return f"PEER_DURATION={duration} '{sys.executable}' '{Path(__file__).resolve()}' peer {scenario}"


def _config(tmp_path: Path, **changes) -> Path:
    text = SIM_DDS_YAML.read_text()
    for key, value in changes.items():
        lines = [(f"    {key}: {value}" if line.strip().startswith(f"{key}:") else line) for line in text.splitlines()]
        text = "\n".join(lines) + "\n"
    out = tmp_path / "runtime.yaml"
    out.write_text(text)
    return out


@needs_namespace
@needs_runtime
@needs_cyclonedds
def test_python_peer_reads_our_lowcmd_and_feeds_lowstate():
    out = run_in_namespace(
        f"{_peer('interop', 4.0)} > /tmp/peer.$$ 2>&1 &\nPEER=$!\n"
        f"'{RUNTIME}' --config '{SIM_DDS_YAML}' --auto-start --duration 3.6 2>&1; echo runtime_rc=$?\n"
        "wait $PEER; echo peer_rc=$?; cat /tmp/peer.$$; rm -f /tmp/peer.$$\n")
    assert "runtime_rc=0" in out and "peer_rc=0" in out, out
    report = json.loads(out.split("PEER ", 1)[1].splitlines()[0])
    assert report["commands"] > 200, out          # ~500 Hz for seconds
    assert report["crc_ok"] == report["commands"], out
    assert report["bad"] == [], out
    assert report["max_kp_before"] > 10.0, out    # standing up: position gains on
    # 20 corrupted LowStates in a row: the link tells the controller to damp (kp = 0).
    assert "LowState CRC failures in a row" in out, out
    assert report["max_kp_after"] == 0.0, out
    assert "dropped LowState: crc mismatch" in out, out


@needs_namespace
@needs_runtime
@needs_cyclonedds
def test_runtime_refuses_another_robot_variant():
    out = run_in_namespace(
        f"{_peer('mismatch', 6.0)} >/dev/null 2>&1 &\nPEER=$!\n"
        f"'{RUNTIME}' --config '{SIM_DDS_YAML}' --duration 2 2>&1; echo runtime_rc=$?\nkill $PEER\n")
    assert "runtime_rc=2" in out, out
    assert "mode_machine 6" in out and "mode_machine 5" in out, out


@needs_namespace
@needs_runtime
@needs_cyclonedds
def test_runtime_refuses_when_rt_lowcmd_already_has_a_publisher():
    out = run_in_namespace(
        f"{_peer('second_writer', 6.0)} >/dev/null 2>&1 &\nPEER=$!\n"
        f"'{RUNTIME}' --config '{SIM_DDS_YAML}' --duration 2 2>&1; echo runtime_rc=$?\nkill $PEER\n")
    assert "runtime_rc=2" in out, out
    assert "another process already publishes rt/lowcmd" in out, out


@needs_namespace
@needs_runtime
def test_runtime_explains_when_nothing_is_discovered(tmp_path):
    config = _config(tmp_path, discovery_timeout_s=1.0)
    started = time.monotonic()
    out = run_in_namespace(f"'{RUNTIME}' --config '{config}' 2>&1; echo runtime_rc=$?\n")
    assert "runtime_rc=1" in out, out
    assert "no rt/lowstate publisher discovered within 1 s" in out, out
    assert "transport.dds.interface" in out, out
    assert time.monotonic() - started < 15


if __name__ == "__main__" and len(sys.argv) >= 3 and sys.argv[1] == "peer":
    sys.exit(peer_main(sys.argv[2]))
