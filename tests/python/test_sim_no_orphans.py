"""`handoff sim` leaves no process behind: after `kill -9` of the CLI, or SIGTERM to its process
group (what `timeout` and CI send), handoff-runtime and handoff-sim-bridge are gone within a
few seconds, and on SIGTERM the log is closed (a complete LCM log that `handoff log report`
reads).

The processes of one run are found by a marker in their environment (children inherit it),
so the test sees exactly its own, however they were re-parented.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

from conftest import REPO_ROOT, skip_unless_sim_available

RUNTIME = REPO_ROOT / "build" / "release" / "runtime" / "handoff-runtime"
BRIDGE = REPO_ROOT / "build" / "release" / "runtime" / "handoff-sim-bridge"
MARKER = "HANDOFF_TEST_RUN"


def _marked(marker: str) -> dict[int, str]:
    """pid -> command name of every process whose environment carries the marker."""
    found = {}
    needle = f"{MARKER}={marker}".encode()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if needle in (entry / "environ").read_bytes().split(b"\0"):
                found[int(entry.name)] = (entry / "comm").read_text().strip()
        except OSError:
            continue
    return found


def _start(tmp_path, marker):
    skip_unless_sim_available(RUNTIME, BRIDGE)
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"), **{MARKER: marker})
    log = tmp_path / "run.lcmlog"
    argv = [sys.executable, "-m", "handoff_tools.cli", "sim", "--lockstep", "--duration", "120",
            "--log", str(log)]
    # SIGINT at its default, as under a terminal: a pytest-xdist worker ignores it, and an
    # ignored SIGINT is inherited across exec.
    proc = subprocess.Popen(argv, cwd=REPO_ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines: list[bytes] = []
    threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, b"")), daemon=True).start()
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        names = set(_marked(marker).values())
        # comm is cut at 15 characters; the policy line means states and commands flow.
        if {"handoff-runtime", "handoff-sim-bri"} <= names and any(b"policy active" in x for x in lines):
            return proc, log, lines
        if proc.poll() is not None:
            pytest.fail(f"handoff sim ended early: {b''.join(lines).decode(errors='replace')[-2000:]}")
        time.sleep(0.2)
    proc.kill()
    pytest.fail("the runtime and the bridge did not reach the policy within 90 s")


def _wait_gone(marker, seconds=15.0) -> dict[int, str]:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        left = _marked(marker)
        if not left:
            return {}
        time.sleep(0.2)
    left = _marked(marker)
    for pid in left:              # do not leave them to the next test
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    return left


def test_kill_9_of_the_cli_leaves_no_process(tmp_path):
    marker = uuid.uuid4().hex
    proc, _, _ = _start(tmp_path, marker)
    proc.kill()
    proc.wait()
    assert _wait_gone(marker) == {}


def test_sigterm_to_the_process_group_stops_everything_and_closes_the_log(tmp_path):
    marker = uuid.uuid4().hex
    proc, log, lines = _start(tmp_path, marker)
    os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=30)
    time.sleep(0.5)               # the reader thread drains the pipe
    out = b"".join(lines)
    assert proc.returncode == 128 + signal.SIGTERM, out.decode(errors="replace")[-2000:]
    assert b"stopped by SIGTERM" in out
    assert _wait_gone(marker) == {}
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
    report = subprocess.run([sys.executable, "-m", "handoff_tools.cli", "log", "report", str(log)],
                            capture_output=True, text=True, cwd=REPO_ROOT, env=env, timeout=120)
    assert report.returncode == 0, report.stderr
    assert '"policy_started"' in report.stdout


@pytest.mark.parametrize("to_group", [False, True], ids=["sigint-to-the-cli-alone", "ctrl-c-to-the-group"])
def test_sigint_stops_the_run_once_and_leaves_no_process(tmp_path, to_group):
    # A terminal's Ctrl-C reaches every process of the group; a supervisor's `kill -INT` only the
    # CLI, whose private-network re-exec must pass it on (it used to wait for the run to end).
    marker = uuid.uuid4().hex
    proc, log, lines = _start(tmp_path, marker)
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    proc.wait(timeout=30)
    time.sleep(0.5)               # the reader thread drains the pipe
    out = b"".join(lines)
    assert proc.returncode == 128 + signal.SIGINT, out.decode(errors="replace")[-2000:]
    assert b"stopped by SIGINT" in out and b"Traceback" not in out, out.decode(errors="replace")[-2000:]
    assert _wait_gone(marker) == {}
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT / "python"))
    report = subprocess.run([sys.executable, "-m", "handoff_tools.cli", "log", "report", str(log)],
                            capture_output=True, text=True, cwd=REPO_ROOT, env=env, timeout=120)
    assert report.returncode == 0, report.stderr
