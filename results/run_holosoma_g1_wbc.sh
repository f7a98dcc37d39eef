#!/usr/bin/env bash
# The composite whole-body controller (walker + masked arm observations + wrist IK + stance).
exec "$(dirname "$0")/run_protocol.sh" results/holosoma_g1_wbc --policy holosoma-g1-wbc --adapter none
