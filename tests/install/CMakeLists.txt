# The installed package: cmake --install into a prefix that is then moved
# (relocatable), the engine's exported link interface, the external example
# of examples/cpp built and run against it, and the Python module from it.
if(NOT BUILD_SHARED_LIBS)
  return()
endif()
set(prefix ${CMAKE_BINARY_DIR}/install-test)
add_test(NAME install.tree
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DPREFIX=${prefix}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/install_tree.cmake)
set_tests_properties(install.tree PROPERTIES FIXTURES_SETUP stride_installed TIMEOUT 300)

add_test(NAME install.link_interface
  COMMAND ${CMAKE_COMMAND} -S ${CMAKE_CURRENT_SOURCE_DIR}/link_interface -B ${prefix}/link_interface
    -DCMAKE_PREFIX_PATH=${prefix}/moved)
set_tests_properties(install.link_interface PROPERTIES FIXTURES_REQUIRED stride_installed TIMEOUT 120
  PASS_REGULAR_EXPRESSION "stride::inference links: ")

add_test(NAME install.example
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR}/examples/cpp -DBINARY=${prefix}/example
    -DPREFIX=${prefix}/moved -P ${CMAKE_CURRENT_SOURCE_DIR}/build_example.cmake)
set_tests_properties(install.example PROPERTIES FIXTURES_REQUIRED stride_installed TIMEOUT 600
  PASS_REGULAR_EXPRESSION "plan: success")

if(TARGET stride_python)
  add_test(NAME install.python
    COMMAND ${STRIDE_PYTHON} -c "import stride, sys; print(stride.__file__); assert stride.__file__.startswith(sys.argv[1]); m = stride.terrain('flat', 0.0, 1); print(stride.CostModel(sys.argv[2]).query(m['elevation'], m['resolution'], m['origin'], [[0, 0, 0, 0.4, 0, 0]]))"
      ${prefix}/moved ${prefix}/moved/share/stride/weights/motion_cost.safetensors)
  set_tests_properties(install.python PROPERTIES FIXTURES_REQUIRED stride_installed TIMEOUT 120
    ENVIRONMENT "PYTHONPATH=${prefix}/moved/${STRIDE_PYTHON_INSTALL_DIR}")
endif()
