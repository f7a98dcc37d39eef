# libFuzzer targets for the YAML loaders, in a tree of their own (clang, HANDOFF_FUZZ=ON):
# only the loader sources they reach are compiled, with ASan + UBSan, into one archive;
# the libraries under them (yaml-cpp, ONNX Runtime, LCM) stay uninstrumented.
#   cmake -S . -B build/fuzz-config -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DHANDOFF_FUZZ=ON
#   cmake --build build/fuzz-config -j2 && ctest --test-dir build/fuzz-config -j2
set(HANDOFF_FUZZ_SECONDS 20 CACHE STRING "Seconds per fuzz target in the ctest run ($HANDOFF_FUZZ_SECONDS overrides)")
set(_sanitizers -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)

set(_loader_sources
  common/yaml_fields.cpp common/robot_config.cpp common/data_dir.cpp common/site_packages.cpp common/log.cpp
  contract/policy_contract.cpp safety/safety_types.cpp
  observation/observation_terms.cpp policy/ort_env.cpp
  controller/controller_config.cpp safety/remote_map.cpp safety/fault_monitor.cpp
  wbc/wbc_spec.cpp transport/lcm/lcm_link.cpp transport/lcm/lcm_conversions.cpp transport/dds/dds_config.cpp
  runtime_file/runtime_file.cpp app/service_config.cpp)
list(TRANSFORM _loader_sources PREPEND "${CMAKE_SOURCE_DIR}/runtime/")
add_library(handoff_fuzz_loaders STATIC ${_loader_sources})
# -UNDEBUG: assertions (Eigen's bounds checks among them) are findings too.
target_compile_options(handoff_fuzz_loaders PUBLIC -g -O1 -UNDEBUG -fsanitize=fuzzer-no-link ${_sanitizers})
target_include_directories(handoff_fuzz_loaders PUBLIC "${CMAKE_SOURCE_DIR}/runtime" "${CMAKE_SOURCE_DIR}/runtime/app")
target_link_libraries(handoff_fuzz_loaders PUBLIC yaml-cpp Eigen3::Eigen onnxruntime::onnxruntime mujoco::mujoco
                      handoff_lcm_types Threads::Threads)
target_compile_definitions(handoff_fuzz_loaders PRIVATE HANDOFF_DEFAULT_SITE_PACKAGES="${HANDOFF_SITE_PACKAGES}")
if(HANDOFF_WITH_DDS)
  # The loader accepts transport.kind: dds only in a build with the DDS transport.
  target_compile_definitions(handoff_fuzz_loaders PUBLIC HANDOFF_WITH_DDS=1)
endif()

# Seeds: the committed configs (YAML only: the ONNX files would only raise -max_len),
# plus every input that once broke a loader (regressions/<target>, also run on their own).
set(_seed_root "${CMAKE_CURRENT_BINARY_DIR}/seeds")
set(_seed_runtime_yaml "${CMAKE_SOURCE_DIR}/config/runtime")
set(_seed_robot_yaml "${CMAKE_SOURCE_DIR}/config/robots")
set(_seed_contract_yaml "${CMAKE_SOURCE_DIR}/config/policies")

set(_fuzz_targets "")
foreach(name runtime_yaml robot_yaml contract_yaml)
  set(target fuzz_${name})
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE handoff_fuzz_loaders)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer ${_sanitizers})
  target_compile_definitions(${target} PRIVATE HANDOFF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  list(APPEND _fuzz_targets ${target})

  file(GLOB _seeds "${_seed_${name}}/*.yaml")
  file(MAKE_DIRECTORY "${_seed_root}/${name}")
  file(COPY ${_seeds} DESTINATION "${_seed_root}/${name}")
  set(_regressions "${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}")
  file(MAKE_DIRECTORY "${_regressions}")

  # The bounded run, from the repo root (the runtime YAML's paths are relative to it).
  add_test(NAME ${target}
           COMMAND ${CMAKE_COMMAND} -DFUZZER=$<TARGET_FILE:${target}> -DSECONDS=${HANDOFF_FUZZ_SECONDS}
                   -DCORPUS=${CMAKE_CURRENT_BINARY_DIR}/corpus/${name} -DSEEDS=${_seed_root}/${name}
                   -DREGRESSIONS=${_regressions} -DARTIFACTS=${CMAKE_CURRENT_BINARY_DIR}/artifacts
                   -P "${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.cmake"
           WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}")
  # Each committed regression input once, and each seed: what once crashed must not again.
  add_test(NAME ${target}_regressions
           COMMAND ${CMAKE_COMMAND} -DFUZZER=$<TARGET_FILE:${target}> -DINPUTS=${_regressions}
                   -DSEEDS=${_seed_root}/${name} -P "${CMAKE_CURRENT_SOURCE_DIR}/run_inputs.cmake"
           WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}")
endforeach()
add_custom_target(handoff_fuzz DEPENDS ${_fuzz_targets})
