#!/usr/bin/env bash
# The workspace protocol's ceiling: an ideal kinematic controller (arm + waist FK, joint limits, no dynamics).
cd "$(dirname "$0")/.." && exec env PYTHONPATH=python .venv/bin/python -m handoff_tools.cli eval kinematic-bound --out results/kinematic_bound --workers 2
