#!/usr/bin/env bash
# <= 10 minutes on one H100: distil the holosoma walker (locomotion teacher) into the HANDOFF
# student with PPO + context-gated KL at the paper's PPO settings (appendix C.5: 4096 envs x
# 24 steps, 5 epochs, 4 mini-batches), export the ONNX with its runtime contract (parity
# and contract checks run inside export), and write everything under OUT.
#
#   training/scripts/h100_student.sh OUT [ITERATIONS]        (default 300 iterations)
#   HANDOFF_DEVICE=cpu HANDOFF_NUM_ENVS=16 training/scripts/h100_student.sh OUT 2   # CPU twin (tests)
#
# Budget: 300 it x 98k transitions; stops itself at 540 s of training wall time (timeout) and
# still exports the newest checkpoint (save interval 25).
set -euo pipefail
OUT=${1:?usage: h100_student.sh OUT [ITERATIONS]}
ITERS=${2:-300}
REPO=$(cd "$(dirname "$0")/../.." && pwd)
PY=${PYTHON:-$REPO/.venv/bin/python}
DEVICE=${HANDOFF_DEVICE:-cuda:0}
ENVS=${HANDOFF_NUM_ENVS:-4096}
BUDGET_S=${HANDOFF_TRAIN_BUDGET_S:-540}
mkdir -p "$OUT"
export PYTHONPATH="$REPO/python:$REPO/training${PYTHONPATH:+:$PYTHONPATH}" WANDB_MODE=disabled
{
  echo "start $(date -Is) device=$DEVICE envs=$ENVS iterations=$ITERS"
  "$PY" -c "import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available())"
} | tee "$OUT/env.txt"
set +e
timeout --signal=INT "$BUDGET_S" "$PY" -m handoff_tools.cli train student --out "$OUT/run" \
  --device "$DEVICE" --num-envs "$ENVS" --iterations "$ITERS" --save-interval 25 2>&1 | tee "$OUT/train.log"
rc=${PIPESTATUS[0]}
set -e
if [ "$rc" -ne 0 ] && [ "$rc" -ne 124 ] && [ "$rc" -ne 130 ]; then echo "train failed rc=$rc" >&2; exit "$rc"; fi
"$PY" -m handoff_tools.cli export "$OUT/run" -o "$OUT/handoff_student.onnx" | tee "$OUT/export.json"
"$PY" -m handoff_tools.cli policy inspect "$OUT/handoff_student.onnx" > "$OUT/inspect.txt"
echo "done $(date -Is) train_rc=$rc" | tee -a "$OUT/env.txt"
