"""The keyboard command source on a pseudo-terminal: velocity and height keys change the
10-D command it answers, within their ranges."""

import os
import sys
import time

from handoff_tools.sim.commands import KeyboardCommand

HOLD = (0.0, 0.0, 0.0, 0.76, 0.097, 0.214, -0.024, 0.097, -0.214, -0.024)


def test_keys_drive_velocity_and_height(monkeypatch):
    master, slave = os.openpty()
    monkeypatch.setattr(sys, "stdin", os.fdopen(slave, "r"))
    source = KeyboardCommand(HOLD)
    try:
        os.write(master, b"ww" + b"j" * 10 + b"a")
        deadline = time.time() + 5
        while time.time() < deadline and source.command_at(0.0)[2] == 0.0:
            time.sleep(0.05)
        c = source.command_at(0.0)
        assert c[0] == 0.2 and c[2] == 0.1
        assert c[3] == 0.3                     # ten steps down, clamped at the range's floor
        assert c[4:] == HOLD[4:]
        os.write(master, b"kk ")
        deadline = time.time() + 5
        while time.time() < deadline and source.command_at(0.0)[0] != 0.0:
            time.sleep(0.05)
        c = source.command_at(0.0)
        assert c[0] == 0.0 and c[2] == 0.0 and abs(c[3] - 0.4) < 1e-9
    finally:
        source.close()
        source._thread.join(timeout=2)   # the reader leaves its select loop before the pty closes
        os.close(master)
