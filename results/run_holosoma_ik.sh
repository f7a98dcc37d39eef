#!/usr/bin/env bash
# Full paper protocol for the holosoma G1 walker + differential-IK arms (resumable:
# rerun the same command to continue an interrupted workspace run).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=results/holosoma_ik
PY="env PYTHONPATH=python .venv/bin/python"
/usr/bin/time -v -o $OUT/time_velocity.txt $PY -m handoff_tools.cli eval velocity --policy holosoma-g1-walk --adapter ik --out $OUT --points-per-axis 20 --workers 2
/usr/bin/time -v -o $OUT/time_workspace.txt $PY -m handoff_tools.cli eval workspace --policy holosoma-g1-walk --adapter ik --out $OUT --discovery 2000 --accuracy 400 --seed 42 --workers 2
$PY -m handoff_tools.cli eval report $OUT
