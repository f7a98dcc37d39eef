"""The reasoner (paper Fig. 3, ~0.001 Hz: once per instruction): grammar first, LLM fallback.

The grammar (grammar.py) answers every instruction it covers without a model. Only when it
cannot parse one, and an LLM is configured, is the instruction sent to the chat endpoint
with a JSON schema for the task list; the answer is checked against the schema, each item
becomes a typed task (the same dataclass checks as the grammar's output) and object and
target phrases get the grammar's normalisation, so both paths hand the same kind of plan
on. Without an LLM the grammar's error is raised with the accepted forms and how to
configure one.
"""

from __future__ import annotations

from handoff_tools.planner import grammar
from handoff_tools.planner.errors import LLMAnswerError, TaskError, UnparsableInstruction
from handoff_tools.planner.llm_client import ChatClient
from handoff_tools.planner.llm_config import ENV_BASE_URL, ENV_MODEL
from handoff_tools.planner.tasks import TASK_TYPES, AtomicTask, GoTo, HandOff, Pick, Place, Plan

MAX_TASKS = 16
_NULLABLE_TEXT = {"type": ["string", "null"], "maxLength": 60}
_NULLABLE_HAND = {"type": ["string", "null"], "enum": ["left", "right", "both", None]}
# Flat items with every key required and nulls for unused ones: the shape OpenAI's strict
# structured outputs accept, and simple enough for small local models.
TASK_LIST_SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["tasks"],
    "properties": {"tasks": {
        "type": "array", "minItems": 1, "maxItems": MAX_TASKS,
        "items": {
            "type": "object",
            "additionalProperties": False,
            "required": ["type", "object", "target", "hand", "from_hand", "to_hand", "squat"],
            "properties": {
                "type": {"type": "string", "enum": sorted(TASK_TYPES)},
                "object": _NULLABLE_TEXT,
                "target": _NULLABLE_TEXT,
                "hand": _NULLABLE_HAND,
                "from_hand": _NULLABLE_HAND,
                "to_hand": _NULLABLE_HAND,
                "squat": {"type": ["boolean", "null"]},
            },
        },
    }},
}

SYSTEM_PROMPT = """You turn a humanoid robot instruction into a JSON list of atomic tasks.
Task types and the fields each uses (set every other field to null):
  go_to:    target (a place or object to walk to, e.g. "table", "shelf", "bin")
  pick:     object (a short noun phrase such as "red box"), hand ("left", "right" or "both"),
            squat (true if the object is on the floor or low, else null)
  place:    object, target (where it goes), hand (the hand holding it)
  hand_off: object, from_hand, to_hand ("left" or "right", different)
Rules: pick an object before placing or handing it off; use "right" when no hand is named;
object and target are plain nouns with adjectives only, no articles. Answer only JSON."""


def _llm_task(item: dict, index: int) -> AtomicTask:
    kind = item["type"]
    where = f"task {index} ({kind})"

    def phrase(key: str, *, target: bool = False) -> str:
        value = item.get(key)
        if not isinstance(value, str):
            raise LLMAnswerError(f"{where}: '{key}' is required")
        try:
            return grammar.target_phrase(grammar.normalise(value)) if target else \
                grammar.noun_phrase(grammar.normalise(value), key)
        except grammar.PhraseError as exc:
            raise LLMAnswerError(f"{where}: {exc}") from None

    try:
        if kind == "go_to":
            return GoTo(phrase("target", target=True))
        if kind == "pick":
            return Pick(phrase("object"), item.get("hand") or "right", item.get("squat"))
        if kind == "place":
            return Place(phrase("object"), phrase("target", target=True), item.get("hand") or "right")
        return HandOff(phrase("object"), item.get("from_hand"), item.get("to_hand"))
    except TaskError as exc:
        raise LLMAnswerError(f"{where}: {exc}") from None


class Reasoner:
    """instruction -> Plan. `llm` is None for grammar only."""

    def __init__(self, llm: ChatClient | None = None):
        self.llm = llm

    def plan(self, instruction: str) -> Plan:
        try:
            return Plan(instruction, tuple(grammar.parse_instruction(instruction)), "grammar")
        except UnparsableInstruction as exc:
            if self.llm is None:
                raise UnparsableInstruction(
                    f"{exc}\nNo LLM fallback is configured (set {ENV_BASE_URL} and {ENV_MODEL}, "
                    "or pass --llm-config FILE).") from None
            grammar_error = exc
        messages = [{"role": "system", "content": SYSTEM_PROMPT},
                    {"role": "user", "content": instruction}]
        answer = self.llm.complete_json(messages, TASK_LIST_SCHEMA, "atomic_tasks")
        try:
            tasks = tuple(_llm_task(item, i) for i, item in enumerate(answer["tasks"]))
        except LLMAnswerError as exc:
            raise LLMAnswerError(f"the grammar could not parse the instruction ({str(grammar_error).splitlines()[0]}) "
                                 f"and the LLM's plan is invalid: {exc}") from None
        return Plan(instruction, tasks, "llm")
