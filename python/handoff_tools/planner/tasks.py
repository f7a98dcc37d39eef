"""Atomic tasks: what the reasoner turns an instruction into and the skill layer executes.

Object and target fields are short noun phrases ("red box", "table"); they are the text
queries the detector is asked for, so they stay plain words, not scene ids.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Union

from handoff_tools.planner.errors import TaskError


class Hand(str, Enum):
    LEFT = "left"
    RIGHT = "right"
    BOTH = "both"

    @classmethod
    def parse(cls, value: object) -> "Hand":
        try:
            return cls(value)
        except ValueError:
            raise TaskError(f"hand must be one of {[h.value for h in cls]}, got {value!r}") from None

    def other(self) -> "Hand":
        """The opposite single hand (a hand-off's receiver)."""
        if self is Hand.BOTH:
            raise TaskError("'both' hands has no other hand")
        return Hand.RIGHT if self is Hand.LEFT else Hand.LEFT


def _phrase(value: object, field: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise TaskError(f"{field} must be a non-empty phrase, got {value!r}")
    return value.strip()


def _normalise_fields(task: object, kind: str, phrases: tuple[str, ...], hands: tuple[str, ...] = ()) -> None:
    """Strip phrase fields and turn hand fields into `Hand`s on a frozen task (raises TaskError)."""
    for name in phrases:
        object.__setattr__(task, name, _phrase(getattr(task, name), f"{kind}.{name}"))
    for name in hands:
        object.__setattr__(task, name, Hand.parse(getattr(task, name)))


@dataclass(frozen=True)
class GoTo:
    """Walk until the target is at the tracker's stand-off distance, facing it."""
    target: str

    def __post_init__(self) -> None:
        _normalise_fields(self, "go_to", ("target",))


@dataclass(frozen=True)
class Pick:
    """Approach the object and grasp it with `hand`.

    squat: True when the words say the object is low ("from the floor", "squat and ...");
    None leaves it to perception: the skill selector lowers z from the object's measured
    height either way, this is the instruction's hint only.
    source: where the object is said to be ("table", "floor"), or None.
    """
    object: str
    hand: Hand
    squat: bool | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        _normalise_fields(self, "pick", ("object",), ("hand",))
        if self.squat is not None and not isinstance(self.squat, bool):
            raise TaskError(f"pick.squat must be true, false or null, got {self.squat!r}")
        if self.source is not None:
            object.__setattr__(self, "source", _phrase(self.source, "pick.source"))


@dataclass(frozen=True)
class Place:
    """Bring the held object over the target and release it."""
    object: str
    target: str
    hand: Hand

    def __post_init__(self) -> None:
        _normalise_fields(self, "place", ("object", "target"), ("hand",))


@dataclass(frozen=True)
class HandOff:
    """Pass the held object from one hand to the other."""
    object: str
    from_hand: Hand
    to_hand: Hand

    def __post_init__(self) -> None:
        _normalise_fields(self, "hand_off", ("object",), ("from_hand", "to_hand"))
        if Hand.BOTH in (self.from_hand, self.to_hand):
            raise TaskError("hand_off is between the left and the right hand, not 'both'")
        if self.from_hand is self.to_hand:
            raise TaskError(f"hand_off from the {self.from_hand.value} hand to itself")


AtomicTask = Union[GoTo, Pick, Place, HandOff]

TASK_TYPES: dict[str, type] = {"go_to": GoTo, "pick": Pick, "place": Place, "hand_off": HandOff}
_TYPE_NAMES = {cls: name for name, cls in TASK_TYPES.items()}


def task_type(task: AtomicTask) -> str:
    return _TYPE_NAMES[type(task)]


def task_to_dict(task: AtomicTask) -> dict:
    """{"type": ..., fields...} with hands as strings (the --json form)."""
    out: dict = {"type": task_type(task)}
    for key, value in vars(task).items():
        out[key] = value.value if isinstance(value, Hand) else value
    return out


def format_task(task: AtomicTask) -> str:
    """pick(object="red box", hand=right): one line per task for people."""
    parts = []
    for key, value in vars(task).items():
        if value is None:
            continue
        parts.append(f"{key}={value.value}" if isinstance(value, Hand) else
                     f'{key}="{value}"' if isinstance(value, str) else f"{key}={value}")
    return f"{task_type(task)}({', '.join(parts)})"


@dataclass(frozen=True)
class Plan:
    """An instruction's atomic tasks, in order; `source` says which parser produced them."""
    instruction: str
    tasks: tuple[AtomicTask, ...]
    source: str           # "grammar" or "llm"

    def to_dict(self) -> dict:
        return {"instruction": self.instruction, "source": self.source,
                "tasks": [task_to_dict(t) for t in self.tasks]}
