#!/usr/bin/env bash
# <= 10 minutes on one H100: train the HANDOFF student from the holosoma walker at the paper's
# PPO batch (appendix C.5: 4096 envs x 24 steps, 5 epochs, 4 mini-batches), export the ONNX with
# its runtime contract (parity and contract checks run inside export), run the paper's
# evaluation protocol on it beside the committed baseline, and write everything under OUT.
#
#   training/scripts/h100_student.sh OUT [ITERATIONS]        (default 300 iterations)
#   HANDOFF_DEVICE=cpu HANDOFF_NUM_ENVS=16 HANDOFF_EVAL=smoke training/scripts/h100_student.sh OUT 2   # CPU twin
#
# HANDOFF_RECIPE picks what is trained:
#   dagger (default)  the walker distilled into all 29 dims by pure distillation (`--distill
#                     walker-whole-body --pure-distill --learning-rate 1e-3`): the recipe that gives a
#                     walking student on CPU (results/training/cpu_demo3/), the fastest way to a
#                     HANDOFF-contract policy with an evaluation row.
#   paper             PPO + context-gated KL with the walker on the body slice, the paper's C.5
#                     settings (adaptive lr, sigma 1.0).
# HANDOFF_EVAL: full (default: velocity sweep 20/axis, workspace 2000 + 400 targets, report),
#   smoke (2 commands/axis, 4 workspace trials with the accuracy target drawn in the box, since 3 discovery trials rarely give a hull: the pipeline only), 0 (none).
# Budget: training stops itself at HANDOFF_TRAIN_BUDGET_S (default 420 s) of wall time and still
# exports the newest checkpoint (save interval 25); the full evaluation takes ~1-2 min on 16 cores.
set -euo pipefail
OUT=${1:?usage: h100_student.sh OUT [ITERATIONS]}
ITERS=${2:-300}
REPO=$(cd "$(dirname "$0")/../.." && pwd)
PY=${PYTHON:-$REPO/.venv/bin/python}
DEVICE=${HANDOFF_DEVICE:-cuda:0}
ENVS=${HANDOFF_NUM_ENVS:-4096}
BUDGET_S=${HANDOFF_TRAIN_BUDGET_S:-420}
RECIPE=${HANDOFF_RECIPE:-dagger}
EVAL=${HANDOFF_EVAL:-full}
case "$RECIPE" in
  dagger) RECIPE_ARGS=(--distill walker-whole-body --pure-distill --learning-rate 1e-3) ;;
  paper) RECIPE_ARGS=(--distill walker) ;;
  *) echo "HANDOFF_RECIPE must be dagger or paper, got '$RECIPE'" >&2; exit 2 ;;
esac
case "$EVAL" in full|smoke|0) ;; *) echo "HANDOFF_EVAL must be full, smoke or 0, got '$EVAL'" >&2; exit 2 ;; esac
WORKERS=$(( $(nproc) < 8 ? $(nproc) : 8 ))
mkdir -p "$OUT"
export PYTHONPATH="$REPO/python:$REPO/training${PYTHONPATH:+:$PYTHONPATH}" WANDB_MODE=disabled
cli() { "$PY" -m handoff_tools.cli "$@"; }
{
  echo "start $(date -Is) device=$DEVICE envs=$ENVS iterations=$ITERS recipe=$RECIPE eval=$EVAL"
  "$PY" -c "import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available())"
} | tee "$OUT/env.txt"
set +e
timeout --signal=INT "$BUDGET_S" "$PY" -m handoff_tools.cli train student --out "$OUT/run" "${RECIPE_ARGS[@]}" \
  --device "$DEVICE" --num-envs "$ENVS" --iterations "$ITERS" --save-interval 25 2>&1 | tee "$OUT/train.log"
rc=${PIPESTATUS[0]}
set -e
if [ "$rc" -ne 0 ] && [ "$rc" -ne 124 ] && [ "$rc" -ne 130 ]; then echo "train failed rc=$rc" >&2; exit "$rc"; fi
cli export "$OUT/run" -o "$OUT/handoff_student.onnx" | tee "$OUT/export.json"
cli policy inspect "$OUT/handoff_student.onnx" > "$OUT/inspect.txt"
if [ "$EVAL" != 0 ]; then
  if [ "$EVAL" = smoke ]; then
    VEL=(--points-per-axis 2 --warmup 0.2 --settle 0.4 --measure 0.4); WS=(--discovery 3 --accuracy 1 --accuracy-targets uniform-box)
  else
    VEL=(--points-per-axis 20); WS=(--discovery 2000 --accuracy 400 --seed 42)
  fi
  cli eval velocity --policy "$OUT/handoff_student.onnx" --adapter none --out "$OUT/eval" --workers "$WORKERS" \
    "${VEL[@]}" > "$OUT/eval_velocity.log" 2>&1
  cli eval workspace --policy "$OUT/handoff_student.onnx" --adapter none --out "$OUT/eval" --workers "$WORKERS" \
    "${WS[@]}" > "$OUT/eval_workspace.log" 2>&1
  cli eval report "$OUT/eval" "$REPO/results/holosoma_ik" --out "$OUT/eval" | tee "$OUT/report.txt"
fi
echo "done $(date -Is) train_rc=$rc" | tee -a "$OUT/env.txt"
