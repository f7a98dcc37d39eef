#!/usr/bin/env bash
# The CPU-demonstration student (the walker distilled into the HANDOFF student, results/training/cpu_demo3/), native 10-D command.
exec "$(dirname "$0")/run_protocol.sh" results/handoff_student_cpu_demo --policy handoff-student-cpu-demo --adapter none
