"""config/systemd/handoff-runtime.service passes `systemd-analyze verify` with no warning.

verify also checks that ExecStart's binary exists; on a development machine
/opt/handoff/bin/handoff-runtime does not, so the installed unit is expected to draw
exactly that one complaint, and a copy with ExecStart pointed at the built binary
(arguments unchanged) must draw none."""

import re
import shutil
import subprocess

import pytest

from conftest import REPO_ROOT, RUNTIME_BINARY

UNIT = REPO_ROOT / "config" / "systemd" / "handoff-runtime.service"
INSTALLED_BINARY = "/opt/handoff/bin/handoff-runtime"

pytestmark = pytest.mark.skipif(shutil.which("systemd-analyze") is None,
                                reason="systemd-analyze not installed (Debian: systemd)")


def verify(unit_path):
    result = subprocess.run(["systemd-analyze", "verify", str(unit_path)], capture_output=True, text=True,
                            timeout=60)
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    return result.returncode, lines


def test_unit_as_installed_only_misses_its_binary(tmp_path):
    copy = tmp_path / UNIT.name
    shutil.copy(UNIT, copy)
    _, lines = verify(copy)
    others = [line for line in lines if f"Command {INSTALLED_BINARY} is not executable" not in line]
    assert others == [], "systemd-analyze verify:\n" + "\n".join(lines)


def test_unit_with_the_built_binary_verifies_clean(tmp_path):
    if not RUNTIME_BINARY.is_file():
        pytest.skip(f"{RUNTIME_BINARY} not built (make build)")
    text = UNIT.read_text()
    assert re.search(rf"^ExecStart={re.escape(INSTALLED_BINARY)} ", text, re.M), "ExecStart moved: update this test"
    copy = tmp_path / UNIT.name
    copy.write_text(text.replace(f"ExecStart={INSTALLED_BINARY} ", f"ExecStart={RUNTIME_BINARY} "))
    rc, lines = verify(copy)
    assert rc == 0 and lines == [], "systemd-analyze verify:\n" + "\n".join(lines)


def test_restart_limit_is_in_the_unit_section():
    section = None
    where = {}
    for line in UNIT.read_text().splitlines():
        if m := re.match(r"^\[(\w+)\]$", line):
            section = m.group(1)
        elif m := re.match(r"^(StartLimitIntervalSec|StartLimitBurst)=", line):
            where[m.group(1)] = section
    assert where == {"StartLimitIntervalSec": "Unit", "StartLimitBurst": "Unit"}
