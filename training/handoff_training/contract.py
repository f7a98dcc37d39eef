"""The student contract's facts that every task and teacher shares: joint order, hold command,
command ranges and the gait clock, read once from the contract template (the file the export
fills in), so training and the runtime cannot disagree on them."""
from __future__ import annotations

from handoff_tools.config_fields import load_yaml
from handoff_tools.paths import STUDENT_TEMPLATE

TEMPLATE = STUDENT_TEMPLATE
CONTRACT: dict = load_yaml(TEMPLATE)

JOINT_NAMES: tuple[str, ...] = tuple(CONTRACT["joint_names"])
NUM_JOINTS = len(JOINT_NAMES)
COMMAND_HOLD: tuple[float, ...] = tuple(CONTRACT["command"]["hold"])

GAIT_PERIOD_S = float(CONTRACT["gait"]["period_s"])
GAIT_OFFSETS: tuple[float, float] = tuple(CONTRACT["gait"]["offsets"])
STAND_STILL_LIN = float(CONTRACT["gait"]["stand_still_lin"])
STAND_STILL_ANG = float(CONTRACT["gait"]["stand_still_ang"])


def command_ranges() -> tuple[tuple[float, float], ...]:
    """[lo, hi] per component of c = [vx, vy, wz, z, pL(3), pR(3)]."""
    r = CONTRACT["command"]["ranges"]
    return (tuple(r["vx"]), tuple(r["vy"]), tuple(r["wz"]), tuple(r["z"]),
            *(tuple(x) for x in r["left_wrist"]), *(tuple(x) for x in r["right_wrist"]))
