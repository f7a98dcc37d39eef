# Runs FUZZER once on every file in INPUTS and SEEDS (libFuzzer runs the files it is given
# as arguments, each once); fails when any of them crashes.
file(GLOB inputs "${INPUTS}/*" "${SEEDS}/*")
list(FILTER inputs EXCLUDE REGEX "/\\.gitkeep$")
if(NOT inputs)
  message(STATUS "no inputs")
  return()
endif()
list(LENGTH inputs count)
execute_process(COMMAND "${FUZZER}" ${inputs} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${FUZZER} crashed on one of ${count} inputs (exit ${rc})")
endif()
message(STATUS "${count} inputs ran clean")
