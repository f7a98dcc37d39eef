"""results/tasks/README.md's table from the results.json files beside this script:
per task the success rate and the failure reasons by count.

    .venv/bin/python results/tasks/summarize.py            # prints the table
    .venv/bin/python results/tasks/summarize.py --write    # and writes it into README.md
"""

from __future__ import annotations

import json
import re
import sys
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
TASKS = ("pick-place", "pick-transport-place", "squat-pick", "bimanual-handoff", "bilateral-pick-place",
         "fall-continuation")
BEGIN, END = "<!-- table: begin (summarize.py) -->", "<!-- table: end -->"


def _reason_kind(reason: str) -> str:
    # Numbers vary per seed (times, distances); counting by the words groups equal causes.
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", reason)


def table() -> str:
    rows = ["| task | success | failures (count: reason) |", "|---|---|---|"]
    for name in TASKS:
        path = HERE / name / "results.json"
        if not path.is_file():
            rows.append(f"| {name} | not run | |")
            continue
        res = json.loads(path.read_text())
        seeds = res["seeds"]
        ok = sum(s["success"] for s in seeds)
        kinds = Counter(_reason_kind(s["reason"]) for s in seeds if not s["success"])
        examples = {}
        for s in seeds:
            if not s["success"]:
                examples.setdefault(_reason_kind(s["reason"]), []).append(s["seed"])
        fails = "; ".join(f"{n}: {k.replace('|', '/')} (seeds {', '.join(map(str, examples[k]))})"
                          for k, n in kinds.most_common())
        rows.append(f"| {name} | {ok}/{len(seeds)} | {fails or '-'} |")
    return "\n".join(rows)


def main(argv: list[str]) -> int:
    text = table()
    print(text)
    if "--write" in argv:
        readme = HERE / "README.md"
        body = readme.read_text()
        if BEGIN not in body or END not in body:
            print(f"{readme}: markers {BEGIN} / {END} missing", file=sys.stderr)
            return 1
        head, rest = body.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        readme.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
