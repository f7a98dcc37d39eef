#!/usr/bin/env bash
# The holosoma G1 walker with differential-IK arms, its arm observations masked.
exec "$(dirname "$0")/run_protocol.sh" results/holosoma_ik_masked --policy holosoma-g1-walk --adapter ik --mask-arm-observations
