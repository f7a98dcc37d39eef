#!/usr/bin/env bash
# Regenerates results/tasks/: the six tasks over seeds 0-9 in-process with holosoma-g1-wbc,
# one rendered rollout per task (seed 0: ~6 frames and rollout.mp4 in NAME/render/), and the
# README table (summarize.py). One sim at a time; ~10-20 min on a 2-core VM.
#   results/tasks/run_tasks.sh [TASK ...]      (default: all six)
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL=${MUJOCO_GL:-osmesa} PYOPENGL_PLATFORM=${PYOPENGL_PLATFORM:-osmesa}
OUT=results/tasks
SCRATCH=$(mktemp -d)
trap 'rm -rf "$SCRATCH"' EXIT
TASKS=("$@")
[ ${#TASKS[@]} -gt 0 ] || TASKS=(pick-place pick-transport-place squat-pick bimanual-handoff bilateral-pick-place
                                 fall-continuation)
for name in "${TASKS[@]}"; do
  rm -rf "$OUT/$name"
  # Exit status 1 = some seed failed: a result, not an error.
  .venv/bin/handoff task run "$name" --policy holosoma-g1-wbc --seeds 0-9 --out "$OUT/$name" || [ $? -eq 1 ]
  .venv/bin/handoff task run "$name" --policy holosoma-g1-wbc --seeds 0 --render --out "$SCRATCH/$name" \
    || [ $? -eq 1 ]
  frames=("$SCRATCH/$name"/render/seed0/frame_*.png)
  mkdir -p "$OUT/$name/render"
  n=${#frames[@]}
  picks=()
  for i in 0 1 2 3 4 5; do picks+=("${frames[$(( i * (n - 1) / 5 ))]}"); done   # six spread over the rollout
  # Re-encoded with a 48-colour palette so the folder stays small (< 400 kB with the mp4).
  .venv/bin/python - "$OUT/$name/render" "${picks[@]}" <<'PY'
import sys
from pathlib import Path
from PIL import Image
out = Path(sys.argv[1])
for src in sys.argv[2:]:
    Image.open(src).convert("RGB").quantize(48).save(out / Path(src).name, optimize=True)
PY
  if [ -f "$SCRATCH/$name/render/seed0/rollout.mp4" ]; then
    cp "$SCRATCH/$name/render/seed0/rollout.mp4" "$OUT/$name/render/"
    .venv/bin/python "$OUT/shrink_render.py" "$OUT/$name/render/rollout.mp4"
  fi
  du -sh "$OUT/$name/render"
done
.venv/bin/python "$OUT/summarize.py" --write
