find_package(GTest REQUIRED)
include(GoogleTest)

# stride_add_test(NAME SOURCES a.cc b.cc LIBS stride::x ...)
# One GoogleTest executable; every TEST in it becomes its own CTest test.
set(STRIDE_TESTS_DIR ${CMAKE_CURRENT_SOURCE_DIR})  # test_util.h
function(stride_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${STRIDE_TESTS_DIR})
  target_compile_definitions(${name} PRIVATE
    STRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    STRIDE_BINARY_DIR="${PROJECT_BINARY_DIR}"
    STRIDE_EXE="$<TARGET_FILE:stride>"
    STRIDE_PYTHON="${STRIDE_PYTHON}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${STRIDE_TEST_TIMEOUT})
endfunction()

foreach(module ${STRIDE_MODULES} apps slurm install)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

# Python tests (pytest) of weights/ and of the file formats.
if(STRIDE_PYTHON)
  add_test(NAME python.pytest
    COMMAND ${STRIDE_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python
      --ignore=${CMAKE_CURRENT_SOURCE_DIR}/python/test_bindings.py
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python.pytest PROPERTIES
    ENVIRONMENT "STRIDE_EXE=$<TARGET_FILE:stride>;STRIDE_BINARY_DIR=${PROJECT_BINARY_DIR}"
    TIMEOUT 900)
  # The Python module against the program: its own test, so it runs beside the others.
  if(STRIDE_PYTHON_MODULE_DIR)
    add_test(NAME python.bindings
      COMMAND ${STRIDE_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python/test_bindings.py
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(python.bindings PROPERTIES
      ENVIRONMENT "STRIDE_EXE=$<TARGET_FILE:stride>;STRIDE_PYTHON_MODULE_DIR=${STRIDE_PYTHON_MODULE_DIR}"
      TIMEOUT 600)
  endif()
else()
  message(WARNING "stride: no python3 with numpy found; Python tests are not registered (run scripts/install-deps.sh)")
endif()
