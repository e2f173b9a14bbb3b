# The `stride` Python module (pybind11, Debian's pybind11-dev), built for the
# Python that has numpy (STRIDE_PYTHON). In the build tree it lies in
# build/python/; `cmake --install` puts it where that Python looks for
# packages under the prefix (/usr/local/lib/python3.X/dist-packages on Debian).

if(NOT STRIDE_PYTHON OR NOT BUILD_SHARED_LIBS)
  message(WARNING "stride: no Python module (needs python3 with numpy and shared libraries)")
  return()
endif()
set(PYTHON_EXECUTABLE ${STRIDE_PYTHON} CACHE FILEPATH "Python of the stride module")
find_package(pybind11 CONFIG)
if(NOT pybind11_FOUND)
  message(WARNING "stride: pybind11 not found: no Python module (run scripts/install-deps.sh)")
  return()
endif()

pybind11_add_module(stride_python stride_module.cc)
set_target_properties(stride_python PROPERTIES
  OUTPUT_NAME stride
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(stride_python PRIVATE
  stride::core stride::config stride::terrain stride::datagen stride::inference stride::planner
  stride::navigation)

execute_process(
  COMMAND ${STRIDE_PYTHON} -c "import sys; v = sys.version_info; print(f'lib/python{v[0]}.{v[1]}/' + ('dist-packages' if any(p.endswith('dist-packages') for p in sys.path) else 'site-packages'))"
  OUTPUT_VARIABLE python_dir OUTPUT_STRIP_TRAILING_WHITESPACE)
set(STRIDE_PYTHON_INSTALL_DIR ${python_dir} CACHE STRING
  "Where cmake --install puts the stride module, relative to the prefix")
stride_relative_rpath(module_rpath ${STRIDE_PYTHON_INSTALL_DIR})
set_target_properties(stride_python PROPERTIES INSTALL_RPATH "${module_rpath}")
install(TARGETS stride_python LIBRARY DESTINATION ${STRIDE_PYTHON_INSTALL_DIR})
# For tests: where the module is, in the build tree and under a prefix.
set(STRIDE_PYTHON_MODULE_DIR ${PROJECT_BINARY_DIR}/python PARENT_SCOPE)
set(STRIDE_PYTHON_INSTALL_DIR ${STRIDE_PYTHON_INSTALL_DIR} PARENT_SCOPE)
