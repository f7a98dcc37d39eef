#!/usr/bin/env bash
# Full paper protocol for the CPU-demonstration student (config/policies/handoff_student_cpu_demo.onnx:
# the holosoma walker distilled into the HANDOFF student on CPU, results/training/cpu_demo3/), native
# 10-D command, no adapter; reported beside the holosoma + IK baseline. Resumable like
# run_holosoma_ik.sh: rerun the same command to continue an interrupted workspace run.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=results/handoff_student_cpu_demo
mkdir -p $OUT
PY="env PYTHONPATH=python .venv/bin/python"
/usr/bin/time -v -o $OUT/time_velocity.txt $PY -m handoff_tools.cli eval velocity --policy handoff-student-cpu-demo --adapter none --out $OUT --points-per-axis 20 --workers 2
/usr/bin/time -v -o $OUT/time_workspace.txt $PY -m handoff_tools.cli eval workspace --policy handoff-student-cpu-demo --adapter none --out $OUT --discovery 2000 --accuracy 400 --seed 42 --workers 2
$PY -m handoff_tools.cli eval report $OUT results/holosoma_ik --out $OUT
