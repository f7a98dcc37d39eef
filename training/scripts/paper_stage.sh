#!/usr/bin/env bash
# One HANDOFF training stage at the paper's scale (appendix C.5: per GPU 4096 envs x 24 steps,
# 5 epochs x 4 mini-batches, adaptive KL; WBC teacher and student 30k updates, locomotion
# teacher 20k, fall-recovery teacher 100k), resumable: rerun the same command to continue.
#
#   training/scripts/paper_stage.sh teacher-wbc      OUT [GPUS]
#   training/scripts/paper_stage.sh teacher-loco     OUT [GPUS]
#   training/scripts/paper_stage.sh teacher-recovery OUT [GPUS]
#   training/scripts/paper_stage.sh student          OUT [GPUS]   # after the three teacher stages
#   training/scripts/paper_stage.sh ablation:NAME    OUT [GPUS]   # a Table 1a row (handoff train --help)
#
# Everything goes to OUT/<stage>/ (checkpoints, TensorBoard, train.log). The student stage then
# exports OUT/student/handoff_student.onnx (contract + parity checked) and runs the paper's
# evaluation protocol on it into OUT/student/eval/. GPUS > 1: one process per GPU (`handoff train
# --gpus`, torch.distributed.run; data-parallel, envs are per GPU). Environment: PYTHON (default the repo's .venv), EXTRA (more
# `handoff train` options, e.g. "--stability" or "--no-dr"), EVAL=0 (export only, no evaluation).
set -euo pipefail
STAGE=${1:?usage: paper_stage.sh STAGE OUT [GPUS]}
OUT=${2:?usage: paper_stage.sh STAGE OUT [GPUS]}
GPUS=${3:-1}
REPO=$(cd "$(dirname "$0")/../.." && pwd)
PY=${PYTHON:-$REPO/.venv/bin/python}
export PYTHONPATH="$REPO/python:$REPO/training${PYTHONPATH:+:$PYTHONPATH}" WANDB_MODE=disabled
case "$STAGE" in
  teacher-wbc|teacher-loco|teacher-recovery|student) TASK=$STAGE; DIR="$OUT/$STAGE" ;;
  ablation:*) TASK=${STAGE#ablation:}; DIR="$OUT/ablation-$TASK" ;;
  *) echo "unknown stage '$STAGE'" >&2; exit 2 ;;
esac
ARGS=(train "$TASK" --out "$DIR")
# Rerunning continues the stage; --resume alone refuses a folder with no checkpoint yet.
compgen -G "$DIR/model_*.pt" > /dev/null && ARGS+=(--resume)
if [ "$STAGE" = student ]; then
  for t in teacher-wbc teacher-loco teacher-recovery; do
    [ -d "$OUT/$t" ] || { echo "student stage needs $OUT/$t: run the $t stage first" >&2; exit 2; }
  done
  ARGS+=(--distill handoff)
fi
if [ "$STAGE" = student ] || [[ "$STAGE" == ablation:* ]]; then
  # Every trained teacher there is; a row uses the ones it names and refuses a missing one.
  for pair in wbc:teacher-wbc loco:teacher-loco amp:teacher-recovery; do
    [ -d "$OUT/${pair#*:}" ] && ARGS+=(--teacher "${pair%%:*}=$OUT/${pair#*:}")
  done
fi
# shellcheck disable=SC2206
ARGS+=(${EXTRA:-})
ARGS+=(--gpus "$GPUS")
mkdir -p "$DIR"
echo "[paper_stage] $(date -Is) handoff ${ARGS[*]}" | tee -a "$DIR/train.log"
"$PY" -m handoff_tools.cli "${ARGS[@]}" 2>&1 | tee -a "$DIR/train.log"
if [ "$STAGE" = student ] || [[ "$STAGE" == ablation:* ]]; then
  "$PY" -m handoff_tools.cli export "$DIR" -o "$DIR/handoff_student.onnx" | tee "$DIR/export.json"
  [ "${EVAL:-1}" = 0 ] && exit 0
  "$PY" -m handoff_tools.cli eval velocity --policy "$DIR/handoff_student.onnx" --out "$DIR/eval"
  "$PY" -m handoff_tools.cli eval workspace --policy "$DIR/handoff_student.onnx" --out "$DIR/eval"
  "$PY" -m handoff_tools.cli eval report "$DIR/eval" "$REPO/results/holosoma_ik" --out "$DIR/eval"
fi
