find_package(GTest REQUIRED)
file(GLOB _test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
if(_test_sources)
  # the counting operator new/delete of the allocation tests (only inside a scope)
  add_executable(handoff_tests ${_test_sources} "${CMAKE_SOURCE_DIR}/runtime/bench/allocation_counter.cpp")
  target_link_libraries(handoff_tests PRIVATE handoff_runtime GTest::gtest_main)
  if(TARGET handoff_sim_bridge)
    target_link_libraries(handoff_tests PRIVATE handoff_sim_bridge)
  endif()
  target_compile_definitions(handoff_tests PRIVATE
    HANDOFF_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    HANDOFF_SITE_PACKAGES="${HANDOFF_SITE_PACKAGES}"
    HANDOFF_PROJECT_VERSION="${PROJECT_VERSION}")
  if(TARGET handoff-bench)
    target_compile_definitions(handoff_tests PRIVATE HANDOFF_BENCH_EXE="$<TARGET_FILE:handoff-bench>")
  endif()
  include(GoogleTest)
  gtest_discover_tests(handoff_tests WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}" DISCOVERY_TIMEOUT 60)
endif()
