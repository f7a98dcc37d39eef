#!/usr/bin/env bash
# The holosoma G1 walker with differential-IK arms (the adapted-interface baseline).
exec "$(dirname "$0")/run_protocol.sh" results/holosoma_ik --policy holosoma-g1-walk --adapter ik
