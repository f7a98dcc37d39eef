#!/bin/sh
# Build the Java classes of our LCM types into one jar, so lcm-spy can decode our channels:
#   scripts/lcm_spy_types.sh [OUT.jar]          (default build/lcm-java/handoff_lcm_types.jar)
#   CLASSPATH=build/lcm-java/handoff_lcm_types.jar .venv/bin/lcm-spy --lcm-url='udpm://239.255.76.67:7667?ttl=0'
# Needs a JDK (javac, jar: Debian openjdk-17-jdk-headless) and lcm-gen + lcm.jar: the LCM wheel
# in .venv has both (scripts/setup.sh); without it, Debian's liblcm-bin and liblcm-java.
set -eu

root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-"$root/build/lcm-java/handoff_lcm_types.jar"}
types="$root/runtime/messages/handoff_lcm.lcm"

need() {
  command -v "$1" >/dev/null 2>&1 && return 0
  echo "error: $1 not found; install a JDK: sudo apt-get install openjdk-17-jdk-headless" >&2
  exit 2
}
need javac
need jar

lcm_gen=""
for candidate in "$root/.venv/bin/lcm-gen" "$(command -v lcm-gen 2>/dev/null || true)"; do
  if [ -n "$candidate" ] && [ -x "$candidate" ]; then lcm_gen=$candidate; break; fi
done
# The wheel keeps lcm.jar beside its binaries; Debian's liblcm-java puts it in /usr/share/java.
lcm_jar=""
for candidate in "$root"/.venv/lib/python3*/site-packages/share/java/lcm.jar /usr/share/java/lcm.jar; do
  if [ -f "$candidate" ]; then lcm_jar=$candidate; break; fi
done
if [ -z "$lcm_gen" ] || [ -z "$lcm_jar" ]; then
  echo "error: lcm-gen or lcm.jar not found: run scripts/setup.sh (the LCM wheel in .venv), or" >&2
  echo "       sudo apt-get install liblcm-bin liblcm-java" >&2
  exit 2
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$lcm_gen" --java --jpath "$work/src" "$types" >/dev/null
# --release 8: the classes load in whatever JVM lcm-spy runs on.
javac -nowarn --release 8 -cp "$lcm_jar" -d "$work/classes" $(find "$work/src" -name '*.java') 2>&1 \
  | grep -v '^warning: \[options\]' || true
[ -n "$(find "$work/classes" -name '*.class')" ] || { echo "error: javac produced no classes" >&2; exit 1; }
mkdir -p "$(dirname "$out")"
jar cf "$out" -C "$work/classes" .
echo "wrote $out"
echo "use: CLASSPATH=$out $(dirname "$lcm_gen")/lcm-spy --lcm-url='udpm://239.255.76.67:7667?ttl=0'"
