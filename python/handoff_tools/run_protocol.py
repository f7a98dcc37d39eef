"""The sim run protocol, one definition for `handoff sim`, the in-process episodes and the tasks.

A run stands the robot up on the bridge's elastic support band (the controller's STAND_UP
after an operator `start`), releases the band on the tick the controller first reports
POLICY, and sends planner commands at 50 Hz of sim time: (0, 0, 0, hold[3:]) until POLICY,
the run's own commands after. A run that has not reached POLICY by the stand-up duration
plus a margin has failed.

`handoff sim` drives the C++ bridge and runtime over LCM, `eval.episode` reproduces the
same run in one process (its C++ stepper is handed these values), and the reports read the
mode numbers back from logs; they agree only while they share these values. The band
parameters and the mode numbers come from the bindings (the bridge's MujocoSimOptions
defaults, the controller's SafetyMode), so the C++ side stays their only owner. They are
read on first use: the planner and the other pure-Python parts that need only the command
period and the helpers import without a built module.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

__all__ = ["BAND_DAMPING", "BAND_HEIGHT", "BAND_LEVEL_DAMPING", "BAND_LEVEL_STIFFNESS", "BAND_STIFFNESS",
           "COMMAND_PERIOD_S", "DAMP_MODE", "PASSIVE_MODE", "POLICY_MODE", "POLICY_START_MARGIN_S",
           "command_period_ticks", "mode_name", "pre_policy_command", "stand_up_deadline_s"]

COMMAND_PERIOD_S = 0.02          # planner commands: 50 Hz of sim time
POLICY_START_MARGIN_S = 10.0     # sim time beyond the stand-up duration allowed to reach POLICY

# Read from the bindings on first use (module __getattr__), then plain module attributes.
_FROM_BINDINGS = frozenset({"BAND_STIFFNESS", "BAND_DAMPING", "BAND_HEIGHT", "BAND_LEVEL_STIFFNESS",
                            "BAND_LEVEL_DAMPING", "PASSIVE_MODE", "POLICY_MODE", "DAMP_MODE"})


@functools.cache
def _bindings() -> dict:
    from handoff_tools._runtime import MujocoSimOptions, SafetyMode

    bridge = MujocoSimOptions()
    values = {
        "BAND_STIFFNESS": bridge.band_stiffness,                # N/m
        "BAND_DAMPING": bridge.band_damping,                    # N s/m
        "BAND_HEIGHT": bridge.band_height,                      # m above the start pelvis, also the rest length
        "BAND_LEVEL_STIFFNESS": bridge.band_level_stiffness,    # N m/rad, keeps the pelvis level
        "BAND_LEVEL_DAMPING": bridge.band_level_damping,        # N m s/rad
        # Ints: telemetry messages and recorded traces carry ints, and the bindings' enum never
        # compares equal to one.
        "PASSIVE_MODE": int(SafetyMode.PASSIVE),
        "POLICY_MODE": int(SafetyMode.POLICY),
        "DAMP_MODE": int(SafetyMode.DAMP),
    }
    globals().update(values)
    values["mode_names"] = {int(value): name for name, value in SafetyMode.__members__.items()}
    return values


def __getattr__(name: str):
    if name not in _FROM_BINDINGS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return _bindings()[name]


def command_period_ticks(rate_hz: float) -> int:
    """Controller ticks between two planner commands at `rate_hz` (10 at 500 Hz)."""
    return int(round(COMMAND_PERIOD_S * rate_hz))


def pre_policy_command(hold: Sequence[float]) -> tuple[float, ...]:
    """The command sent until POLICY: no velocity, the contract's hold for everything else."""
    return (0.0, 0.0, 0.0) + tuple(float(v) for v in hold[3:])


def stand_up_deadline_s(stand_up_duration_s: float) -> float:
    """Sim time after the first state by which the controller must have reported POLICY."""
    return stand_up_duration_s + POLICY_START_MARGIN_S


def mode_name(mode: int) -> str:
    """A telemetry mode number as SafetyMode names it; 'unknown' before the first message (< 0)."""
    if mode < 0:
        return "unknown"
    return _bindings()["mode_names"].get(int(mode), f"mode {mode}")
