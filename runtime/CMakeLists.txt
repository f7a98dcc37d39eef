# The runtime library: command -> observation -> policy -> action -> tracker, with the
# safety state machine beside it and the controller composing them. One folder per
# stage; every .cpp in those folders belongs to the library.
set(HANDOFF_RUNTIME_STAGES common command observation policy action filter tracker safety controller loop transport)
set(_runtime_sources "")
foreach(stage IN LISTS HANDOFF_RUNTIME_STAGES)
  file(GLOB_RECURSE _stage_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*.cpp")
  list(APPEND _runtime_sources ${_stage_sources})
endforeach()

# LCM message types, generated at build time for C++ (and Python, into the package).
set(HANDOFF_LCM_FILE "${CMAKE_CURRENT_SOURCE_DIR}/messages/handoff_lcm.lcm")
set(HANDOFF_LCM_CPP_DIR "${CMAKE_BINARY_DIR}/generated/lcm_cpp")
set(HANDOFF_LCM_PY_DIR "${CMAKE_SOURCE_DIR}/python/handoff_tools/_generated")
add_custom_command(
  OUTPUT "${HANDOFF_LCM_CPP_DIR}/handoff_lcm/command_t.hpp" "${HANDOFF_LCM_PY_DIR}/handoff_lcm/__init__.py"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${HANDOFF_LCM_CPP_DIR}" "${HANDOFF_LCM_PY_DIR}"
  COMMAND lcm-gen --cpp --cpp-std=c++11 --cpp-hpath "${HANDOFF_LCM_CPP_DIR}" "${HANDOFF_LCM_FILE}"
  COMMAND lcm-gen --python --ppath "${HANDOFF_LCM_PY_DIR}" "${HANDOFF_LCM_FILE}"
  COMMAND ${CMAKE_COMMAND} -E touch "${HANDOFF_LCM_PY_DIR}/__init__.py"
  DEPENDS "${HANDOFF_LCM_FILE}"
  COMMENT "lcm-gen handoff_lcm")
add_custom_target(handoff_lcm_gen DEPENDS "${HANDOFF_LCM_CPP_DIR}/handoff_lcm/command_t.hpp")
add_library(handoff_lcm_types INTERFACE)
add_dependencies(handoff_lcm_types handoff_lcm_gen)
target_include_directories(handoff_lcm_types INTERFACE "${HANDOFF_LCM_CPP_DIR}")
target_link_libraries(handoff_lcm_types INTERFACE lcm::lcm)

add_library(handoff_runtime STATIC ${_runtime_sources})
target_include_directories(handoff_runtime PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(handoff_runtime
  PUBLIC Eigen3::Eigen yaml-cpp onnxruntime::onnxruntime mujoco::mujoco handoff_lcm_types Threads::Threads)
# `pkg:` ONNX references resolve here unless $HANDOFF_SITE_PACKAGES overrides it.
target_compile_definitions(handoff_runtime PRIVATE HANDOFF_DEFAULT_SITE_PACKAGES="${HANDOFF_SITE_PACKAGES}")

# handoff-runtime: the deployed controller process (LCM planner link, robot/sim link).
file(GLOB _app_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/app/*.cpp")
if(_app_sources)
  add_executable(handoff-runtime ${_app_sources})
  target_link_libraries(handoff-runtime PRIVATE handoff_runtime)
endif()

# handoff-sim-bridge: MuJoCo physics speaking the robot's side of the link.
file(GLOB _bridge_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/sim_bridge/*.cpp")
if(_bridge_sources)
  list(FILTER _bridge_sources EXCLUDE REGEX ".*/main\\.cpp$")
  add_library(handoff_sim_bridge STATIC ${_bridge_sources})
  target_link_libraries(handoff_sim_bridge PUBLIC handoff_runtime mujoco::mujoco)

  # The bridge's scene, generated from the robot YAML and mjlab's G1 at build time
  # (python/handoff_tools/sim/scene.py). Tests find it through HANDOFF_SCENE_XML.
  set(HANDOFF_ROBOT_YAML "${CMAKE_SOURCE_DIR}/config/robots/g1_29dof.yaml")
  set(HANDOFF_SCENE_XML "${CMAKE_BINARY_DIR}/scene/g1_scene.xml")
  add_custom_command(
    OUTPUT "${HANDOFF_SCENE_XML}"
    COMMAND ${CMAKE_COMMAND} -E env "PYTHONPATH=${CMAKE_SOURCE_DIR}/python"
            "${HANDOFF_PYTHON}" -m handoff_tools.sim.scene --robot "${HANDOFF_ROBOT_YAML}" --out "${HANDOFF_SCENE_XML}"
    DEPENDS "${CMAKE_SOURCE_DIR}/python/handoff_tools/sim/scene.py" "${HANDOFF_ROBOT_YAML}"
    COMMENT "handoff_tools.sim.scene -> ${HANDOFF_SCENE_XML}")
  add_custom_target(handoff_scene ALL DEPENDS "${HANDOFF_SCENE_XML}")
  add_dependencies(handoff_sim_bridge handoff_scene)
  target_compile_definitions(handoff_sim_bridge PUBLIC HANDOFF_SCENE_XML="${HANDOFF_SCENE_XML}")
  # For the multi-process tests (they skip when a binary is missing).
  target_compile_definitions(handoff_sim_bridge PUBLIC
    HANDOFF_SIM_BRIDGE_EXE="${CMAKE_CURRENT_BINARY_DIR}/handoff-sim-bridge"
    HANDOFF_RUNTIME_EXE="${CMAKE_CURRENT_BINARY_DIR}/handoff-runtime")
  add_executable(handoff-sim-bridge "${CMAKE_CURRENT_SOURCE_DIR}/sim_bridge/main.cpp")
  target_link_libraries(handoff-sim-bridge PRIVATE handoff_sim_bridge)
endif()

# handoff-bench: latency / allocation / jitter figures (scripts/bench).
file(GLOB _bench_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp")
if(_bench_sources)
  add_executable(handoff-bench ${_bench_sources})
  target_link_libraries(handoff-bench PRIVATE handoff_runtime)
endif()
