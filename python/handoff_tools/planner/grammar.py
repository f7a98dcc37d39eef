"""The reasoner's grammar: regular expressions over clauses, no model.

An instruction is lower-cased, stripped of politeness ("please", "could you") and split
into clauses at "then", "and", commas and full stops. Each clause must match one form:

  go_to     walk | go | move | navigate | head | come | step | run  [over|back] to|towards TARGET
            approach TARGET
  pick      pick [up] | grab | grasp | take | lift | get | fetch | collect | retrieve  OBJECT [up]
            [from|off TARGET] [with the left|right|both hand(s)]; "squat and ...", "from the floor"
            mark the pick as low (a squat hint)
  place     put | place | drop | set | lay | leave | deposit | stack | move  OBJECT [down]
            on|onto|in|into|inside|at|next to|beside  TARGET  [with ... hand]
  transport carry | bring | take | transport | deliver | move  OBJECT to|towards TARGET
            (= pick if not held, go_to TARGET, place)
  hand_off  hand | pass | give | transfer | move | hand over | hand off  OBJECT [over]
            to your left|right|other hand;  "switch|swap|change hands"
  a clause without a verb repeats the previous clause's verb ("pick the red box with the
  left hand and the blue box with the right hand").

Pronouns (it, them, that, this) refer to what the plan holds at that point; placing an
object that is not held inserts its pick first ("put the box on the table" = pick, place).
A pick without a hand takes the first free of right, left. Target nouns are canonical:
desk/counter/workbench -> table, rack/shelves/bookshelf -> shelf, basket/bucket/container/
crate/trash can -> bin; other nouns are kept as said.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from handoff_tools.planner.errors import TaskError, UnparsableInstruction
from handoff_tools.planner.tasks import AtomicTask, GoTo, Hand, HandOff, Pick, Place

ACCEPTED_FORMS = (
    "walk to the shelf  |  go to the table  |  approach the bin",
    "pick up the red box [with your left hand | with both hands]  |  grab / take / lift the cube",
    "squat and pick up the ball  |  pick the ball up from the floor",
    "put / place / drop the box on / in the table / shelf / bin",
    "carry / bring / take the box to the shelf",
    "hand the cube to your left hand  |  pass it to the other hand  |  switch hands",
    "compounds joined by 'and', 'then', commas: pick the red box and put it on the table",
)

_GO = r"(?:walk|go|move|navigate|head|come|step|run|proceed|drive)"
_PICK = r"(?:pick\s+up|pick|grab|grasp|take|lift\s+up|lift|get|fetch|collect|retrieve|seize)"
_PLACE = (r"(?:put\s+down|put|place\s+down|place|drop\s+off|drop|set\s+down|set|lay\s+down|lay|leave|deposit|"
          r"stack|move)")
_TRANSPORT = r"(?:carry|bring|take|transport|deliver|move)"
_HANDOFF = r"(?:hand\s+over|hand\s+off|hand|pass|give|transfer|move|switch)"
_PLACE_PREP = r"(?:on\s+top\s+of|onto|on|into|inside\s+of|inside|in|at|next\s+to|beside|near)"
_SIDE = r"(?:left|right)"
_POSSESSIVE = r"(?:your|the|my|its|his|her)"
_GRIP_NOUN = r"(?:hands?|arms?|grippers?)"

_GO_RE = re.compile(rf"^{_GO}\s+(?:over\s+|back\s+)?(?:up\s+)?(?:to|towards|toward)\s+(?P<target>.+)$|"
                    rf"^approach\s+(?P<target2>.+)$")
_PICK_RE = re.compile(rf"^{_PICK}\s+(?P<object>.+?)(?:\s+up)?"
                      rf"(?:\s+(?:from|off\s+of|off|on\s+top\s+of|on|at|in)\s+(?P<source>.+))?$")
_PLACE_RE = re.compile(rf"^(?P<verb>{_PLACE})\s+(?P<object>.+?)(?:\s+down)?\s+{_PLACE_PREP}\s+(?P<target>.+)$")
_TRANSPORT_RE = re.compile(rf"^{_TRANSPORT}\s+(?P<object>.+?)\s+(?:over\s+|back\s+)?(?:to|towards|toward)\s+"
                           rf"(?P<target>.+)$")
_HANDOFF_RE = re.compile(
    rf"^{_HANDOFF}\s+(?P<object>.+?)(?:\s+over)?(?:\s+from\s+{_POSSESSIVE}?\s*(?P<from>{_SIDE})\s+{_GRIP_NOUN})?"
    rf"\s+(?:to|into|in)\s+{_POSSESSIVE}?\s*(?P<to>{_SIDE}|other)\s+{_GRIP_NOUN}$")
_SWITCH_RE = re.compile(rf"^(?:switch|swap|change)\s+{_GRIP_NOUN}$")

_HAND_RES = (
    re.compile(rf"\s*\b(?:with|using|in|by)\s+(?:{_POSSESSIVE}|one)?\s*(?P<hand>{_SIDE}|both|two)\s+{_GRIP_NOUN}\b"),
    re.compile(rf"\s*\b(?P<hand>{_SIDE})[- ]handed\b"),
    re.compile(r"\s*\b(?P<hand>bimanually|with\s+both)\b"),
)
_LOW_SOURCE_RE = re.compile(r"\s*\b(?:from|off|on|at)\s+(?:the\s+)?(?P<low>floor|ground)\b")
_SQUAT_PREFIX_RE = re.compile(r"^(?:squat|crouch|kneel|bend)(?:\s+down)?(?:\s+and)?\s*")
_FILLER_RE = re.compile(r"^(?:(?:and|then|first|next|finally|now|also|after\s+that|afterwards)\s+)+")
_POLITE_RE = re.compile(r"^(?:(?:hey\s+)?robot,?\s+|please,?\s+|(?:could|can|would|will)\s+you\s+(?:please\s+)?|"
                        r"i\s+(?:want|need|would\s+like|'d\s+like)\s+you\s+to\s+)+")
_TRAILING_RE = re.compile(r"(?:\s+(?:please|for\s+me|now|thanks|thank\s+you))+$")
_SPLIT_RE = re.compile(r"\s*(?:[.;!?]+|,\s*(?:and\s+)?then\b|,\s*and\b|,|\band\s+then\b|\bthen\b|\bafter\s+that\b|"
                       r"\bafterwards\b|\band\b)\s*")
ARTICLES = {"the", "a", "an", "that", "this", "those", "these", "your", "my", "some", "one"}
_ALL_PRONOUNS = {"them", "both", "both of them", "all of them"}
_PRONOUNS = {"it", "that", "this", "this one", "that one", "the object", "the thing"} | _ALL_PRONOUNS
# Words that never belong inside an object or target phrase: their presence means the clause
# was split wrongly or the grammar misread it, so it fails instead of yielding an odd query.
_RESERVED = {"to", "on", "onto", "in", "into", "with", "from", "off", "then", "and", "hand", "hands", "pick", "put",
             "place", "drop", "walk", "go", "grab", "take", "carry", "bring", "up", "down", "please", "gripper", "it",
             "them", "towards", "toward", "at", "by", "using", "of"}
TARGET_SYNONYMS = {"desk": "table", "counter": "table", "workbench": "table", "countertop": "table",
                    "rack": "shelf", "shelves": "shelf", "bookshelf": "shelf", "shelving": "shelf",
                    "basket": "bin", "bucket": "bin", "container": "bin", "crate": "bin", "trashcan": "bin",
                    "trash can": "bin", "trash bin": "bin", "dustbin": "bin", "wastebasket": "bin"}
_MAX_PHRASE_WORDS = 5


class PhraseError(UnparsableInstruction):
    """A clause or phrase that no form matches; parse_instruction names the clause around it."""


def normalise(text: str) -> str:
    """Lower case, plain apostrophes, punctuation kept only where it separates clauses."""
    text = text.lower().replace("\u2019", "'").replace("\u2018", "'")
    text = re.sub(r"[^a-z0-9'\-.,;!? ]+", " ", text)
    return re.sub(r"\s+", " ", text).strip()


def noun_phrase(text: str, what: str) -> str:
    """`the big red box` -> `big red box`; refuses phrases that carry verbs or prepositions."""
    words = text.split()
    while words and words[0] in ARTICLES:
        words = words[1:]
    phrase = " ".join(words)
    if not words or len(words) > _MAX_PHRASE_WORDS or not re.fullmatch(r"[a-z0-9][a-z0-9 \-]*", phrase) \
            or any(w in _RESERVED for w in words):
        raise PhraseError(f"'{text}' is not a plain {what} name")
    return phrase


def target_phrase(text: str) -> str:
    """A place or go-to target with the canonical receptacle noun (desk -> table)."""
    phrase = noun_phrase(text, "target")
    for synonym, canonical in sorted(TARGET_SYNONYMS.items(), key=lambda kv: -len(kv[0])):
        if phrase == synonym or phrase.endswith(" " + synonym):
            return phrase[: len(phrase) - len(synonym)] + canonical
    return phrase


@dataclass
class _Holding:
    """What the plan holds after each task, so pronouns and hands resolve in order."""
    held: dict[str, Hand] = field(default_factory=dict)   # object -> hand, in pick order

    def busy(self) -> set[Hand]:
        out: set[Hand] = set()
        for hand in self.held.values():
            out |= {Hand.LEFT, Hand.RIGHT} if hand is Hand.BOTH else {hand}
        return out

    def free_hand(self) -> Hand:
        for hand in (Hand.RIGHT, Hand.LEFT):
            if hand not in self.busy():
                return hand
        raise PhraseError("both hands are already holding something")

    def resolve(self, phrase: str) -> list[str]:
        """Pronouns -> held objects: `them` / `both` all of them, `it` / `that` the latest."""
        phrase = phrase.strip()
        if phrase not in _PRONOUNS:
            return [noun_phrase(phrase, "object")]
        if not self.held:
            raise PhraseError(f"'{phrase}' refers to nothing held")
        names = list(self.held)
        return names if phrase in _ALL_PRONOUNS else [names[-1]]


def _hand_of(clause: str) -> tuple[str, Hand | None]:
    for pattern in _HAND_RES:
        match = pattern.search(clause)
        if match:
            word = match.group("hand")
            hand = Hand.BOTH if word in ("both", "two", "bimanually") or word.startswith("with") else Hand(word)
            return (clause[: match.start()] + clause[match.end():]).strip(), hand
    return clause, None


def _clauses(instruction: str) -> list[str]:
    text = _TRAILING_RE.sub("", _POLITE_RE.sub("", normalise(instruction)))
    parts = [_TRAILING_RE.sub("", _POLITE_RE.sub("", _FILLER_RE.sub("", p.strip()))) for p in _SPLIT_RE.split(text)]
    return [p for p in parts if p]


_VERB_RE = re.compile(rf"^(?:{_PICK}|{_PLACE}|{_TRANSPORT}|{_HANDOFF}|{_GO}|approach|squat|crouch|kneel|bend)\b")


class _Parser:
    def __init__(self) -> None:
        self.tasks: list[AtomicTask] = []
        self.holding = _Holding()
        self.squat_next = False

    # --- the forms -------------------------------------------------------------------------
    def pick(self, name: str, hand: Hand | None, squat: bool, source: str | None) -> None:
        if name in self.holding.held:
            raise PhraseError(f"the {name} is already held")
        hand = hand or self.holding.free_hand()
        wanted = {Hand.LEFT, Hand.RIGHT} if hand is Hand.BOTH else {hand}
        if wanted & self.holding.busy():
            raise PhraseError(f"the {hand.value} hand is already holding something")
        self.tasks.append(Pick(name, hand, True if squat or self.squat_next else None, source))
        self.holding.held[name] = hand
        self.squat_next = False

    def place(self, name: str, target: str, hand: Hand | None) -> None:
        if name not in self.holding.held:
            self.pick(name, hand, False, None)
        held_hand = self.holding.held.pop(name)
        if hand is not None and hand is not held_hand:
            raise PhraseError(f"the {name} is held in the {held_hand.value} hand, not the {hand.value}")
        self.tasks.append(Place(name, target, held_hand))

    def hand_off(self, name: str, from_word: str | None, to_word: str) -> None:
        if name not in self.holding.held:        # "hand the cube to your left hand": pick it first
            to_single = Hand(to_word) if to_word != "other" else None
            self.pick(name, Hand(from_word) if from_word else to_single.other() if to_single else None, False, None)
        held = self.holding.held[name]
        if held is Hand.BOTH:
            raise PhraseError(f"the {name} is held with both hands; nothing to hand over")
        to_hand = held.other() if to_word == "other" else Hand(to_word)
        from_hand = Hand(from_word) if from_word else held
        if held is not from_hand:
            raise PhraseError(f"the {name} is in the {held.value} hand, not the {from_hand.value}")
        try:
            self.tasks.append(HandOff(name, from_hand, to_hand))
        except TaskError as exc:
            raise PhraseError(str(exc)) from None
        self.holding.held[name] = to_hand

    # --- one clause --------------------------------------------------------------------------
    def clause(self, text: str) -> None:
        text, squat = self._squat_prefix(text)
        if not text:                       # "squat down" alone: the next pick is low
            self.squat_next = True
            return
        match = _SWITCH_RE.match(text)
        if match:
            if not self.holding.held:
                raise PhraseError("'switch hands' with nothing held")
            name = list(self.holding.held)[-1]
            self.hand_off(name, None, "other")
            return
        match = _HANDOFF_RE.match(text)
        if match:
            for name in self.holding.resolve(match.group("object")):
                self.hand_off(name, match.group("from"), match.group("to"))
            return
        text, hand = _hand_of(text)
        text, low = self._low_source(text)
        match = _GO_RE.match(text)
        if match:
            self.tasks.append(GoTo(target_phrase(match.group("target") or match.group("target2"))))
            return
        match = _TRANSPORT_RE.match(text)
        if match and not _PLACE_RE.match(text):
            target = target_phrase(match.group("target"))
            names = self.holding.resolve(match.group("object"))
            for name in names:
                if name not in self.holding.held:
                    self.pick(name, hand, squat or low, "floor" if low else None)
            self.tasks.append(GoTo(target))
            for name in names:
                self.place(name, target, None)
            return
        match = _PLACE_RE.match(text)
        if match:
            target = target_phrase(match.group("target"))
            for name in self.holding.resolve(match.group("object")):
                self.place(name, target, hand)
            return
        match = _PICK_RE.match(text)
        if match:
            source = target_phrase(match.group("source")) if match.group("source") else ("floor" if low else None)
            for name in self.holding.resolve(match.group("object")):
                self.pick(name, hand, squat or low, source)
            return
        raise PhraseError("no accepted form matches")

    @staticmethod
    def _squat_prefix(text: str) -> tuple[str, bool]:
        match = _SQUAT_PREFIX_RE.match(text)
        return (text[match.end():].strip(), True) if match else (text, False)

    @staticmethod
    def _low_source(text: str) -> tuple[str, bool]:
        match = _LOW_SOURCE_RE.search(text)
        return ((text[: match.start()] + text[match.end():]).strip(), True) if match else (text, False)


def parse_instruction(instruction: str) -> list[AtomicTask]:
    """The atomic tasks of `instruction`; raises UnparsableInstruction naming the clause."""
    clauses = _clauses(instruction)
    if not clauses:
        raise UnparsableInstruction(_unparsable_message(instruction, None, "the instruction is empty"))
    parser = _Parser()
    previous_verb: str | None = None
    for clause in clauses:
        core = _SQUAT_PREFIX_RE.sub("", clause)
        verb_match = _VERB_RE.match(core)
        if verb_match:
            previous_verb = verb_match.group(0)
        elif core and previous_verb is not None:     # "... and the blue box with the right hand"
            clause = f"{clause[: len(clause) - len(core)]}{previous_verb} {core}"
        try:
            parser.clause(clause)
        except PhraseError as exc:
            raise UnparsableInstruction(_unparsable_message(instruction, clause, str(exc))) from None
    if not parser.tasks:
        raise UnparsableInstruction(_unparsable_message(instruction, None, "it names no task"))
    return parser.tasks


def _unparsable_message(instruction: str, clause: str | None, why: str) -> str:
    where = f"clause '{clause}': {why}" if clause else why
    forms = "\n".join(f"  {form}" for form in ACCEPTED_FORMS)
    return f"cannot parse instruction '{instruction}' ({where}). Accepted forms:\n{forms}"
