"""`handoff plan "INSTRUCTION" [--json]`: print the reasoner's atomic tasks.

Exit status 0 with the plan, 2 with one error message (unparsable instruction, LLM down or
answering garbage, bad --llm-config file).
"""

from __future__ import annotations

import argparse
import json
import sys

from handoff_tools.planner.errors import PlannerError
from handoff_tools.planner.llm_client import ChatClient
from handoff_tools.planner.llm_config import load_llm_config
from handoff_tools.planner.reasoner import Reasoner
from handoff_tools.planner.tasks import format_task


def add_plan_parser(sub: argparse._SubParsersAction) -> None:
    plan = sub.add_parser("plan", help="parse an instruction into atomic tasks (reasoner: grammar + LLM fallback)")
    plan.add_argument("instruction", metavar="INSTRUCTION", help='e.g. "pick the red box and put it on the table"')
    plan.add_argument("--json", action="store_true", help="print the plan as JSON")
    plan.add_argument("--llm-config", default=None, metavar="FILE",
                      help="YAML with an `llm:` block (base_url, model, api_key_env, timeout_s); "
                           "HANDOFF_LLM_* environment variables override it")
    plan.add_argument("--no-llm", action="store_true", help="grammar only, even when an LLM is configured")
    plan.set_defaults(plan_func=cmd_plan)


def cmd_plan(args: argparse.Namespace) -> int:
    try:
        config = None if args.no_llm else load_llm_config(args.llm_config)
        plan = Reasoner(ChatClient(config) if config else None).plan(args.instruction)
    except PlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(plan.to_dict(), indent=1))
    else:
        print(f"{len(plan.tasks)} atomic task(s), parsed by the {plan.source}:")
        for i, task in enumerate(plan.tasks, 1):
            print(f"  {i}. {format_task(task)}")
    return 0
