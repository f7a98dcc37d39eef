# One bounded libFuzzer run (the fuzz_<target> tests):
#   cmake -DFUZZER=... -DSECONDS=20 -DCORPUS=... -DSEEDS=... -DREGRESSIONS=... -DARTIFACTS=... -P run_fuzzer.cmake
# $HANDOFF_FUZZ_SECONDS overrides SECONDS (`make fuzz` runs longer). New inputs land in
# CORPUS (kept between runs); a crash lands in ARTIFACTS and fails the run.
if(DEFINED ENV{HANDOFF_FUZZ_SECONDS})
  set(SECONDS "$ENV{HANDOFF_FUZZ_SECONDS}")
endif()
get_filename_component(name "${FUZZER}" NAME)
file(MAKE_DIRECTORY "${CORPUS}" "${ARTIFACTS}")
execute_process(COMMAND "${FUZZER}" -max_total_time=${SECONDS} -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
                        -artifact_prefix=${ARTIFACTS}/${name}- "${CORPUS}" "${SEEDS}" "${REGRESSIONS}"
                RESULT_VARIABLE rc ERROR_VARIABLE log OUTPUT_VARIABLE out)
string(REGEX MATCH "stat::number_of_executed_units: [0-9]+" runs "${log}")
string(REGEX MATCH "cov: [0-9]+ ft: [0-9]+ corp: [0-9]+/[0-9]+[a-zA-Z]*" cov "${log}")
if(NOT rc EQUAL 0)
  message("${log}")
  message(FATAL_ERROR "${name}: crashed (exit ${rc}); the input is in ${ARTIFACTS}")
endif()
message(STATUS "${name}: ${SECONDS} s clean, ${runs}; ${cov}")
