#!/bin/sh
# End-to-end latency over the robot's DDS link on loopback: handoff-sim-bridge
# --transport dds (the robot side, 500 Hz LowState) and handoff-runtime (500 Hz LowCmd
# writer) in a private network namespace; the runtime's --latency-out records, per
# LowState, the time from taking it off the DDS reader to its LowCmd's dds_write
# returning, and the LowCmd writer's period. Free-running, then lockstep.
#   scripts/bench_dds_latency.sh [BUILD_DIR] [SECONDS]     (default build/release, 20)
# JSON in build/bench/dds_latency_{free,lockstep}.json.
set -eu
BUILD=${1:-build/release}
SECONDS_RUN=${2:-20}
cd "$(dirname "$0")/.."
mkdir -p build/bench
OUT=$PWD/build/bench
exec unshare -rn sh -c "
set -eu
ip link set lo up && ip link set lo multicast on && ip route add 239.0.0.0/8 dev lo
for MODE in free lockstep; do
  FLAG=''; [ \$MODE = lockstep ] && FLAG='--lockstep'
  $BUILD/runtime/handoff-sim-bridge --scene $BUILD/scene/g1_scene.xml --robot config/robots/g1_29dof.yaml \
      --config config/runtime/sim_dds.yaml --transport dds --band \$FLAG --duration $((SECONDS_RUN + 30)) \
      >$OUT/dds_bridge_\$MODE.log 2>&1 &
  BRIDGE=\$!
  $BUILD/runtime/handoff-runtime --config config/runtime/sim_dds.yaml \$FLAG --auto-start --duration $SECONDS_RUN \
      --latency-out $OUT/dds_latency_\$MODE.json >$OUT/dds_runtime_\$MODE.log 2>&1 || true
  kill -TERM \$BRIDGE 2>/dev/null || true; wait \$BRIDGE 2>/dev/null || true
  echo \"\$MODE: \$(grep 'latency state_to_command' $OUT/dds_runtime_\$MODE.log | sed 's/^<5>.runtime. //')\"
done
"
