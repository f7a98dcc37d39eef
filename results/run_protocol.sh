#!/usr/bin/env bash
# The paper's protocol for one controller into OUT, then the report of every results folder
# (results/report.md). Resumable: rerun the same command to continue an interrupted run.
# Usage: results/run_protocol.sh OUT --policy NAME [--adapter ik] [other `handoff eval` options]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=$1; shift
EVAL="env PYTHONPATH=python .venv/bin/python -m handoff_tools.cli eval"
$EVAL velocity --out "$OUT" --points-per-axis 20 --workers 2 "$@"
$EVAL workspace --out "$OUT" --discovery 2000 --accuracy 400 --seed 42 --workers 2 --kinematic-bound results/kinematic_bound "$@"
$EVAL report results --out results
