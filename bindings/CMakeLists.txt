find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
file(GLOB _binding_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
if(_binding_sources)
  pybind11_add_module(_runtime ${_binding_sources})
  target_link_libraries(_runtime PRIVATE handoff_runtime)
  if(TARGET handoff_sim_bridge)
    target_link_libraries(_runtime PRIVATE handoff_sim_bridge)
  endif()
  # Lands inside the Python package so `import handoff_tools._runtime` works from the tree.
  set_target_properties(_runtime PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY "${CMAKE_SOURCE_DIR}/python/handoff_tools")
endif()
