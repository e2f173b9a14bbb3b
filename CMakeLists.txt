cmake_minimum_required(VERSION 3.22)
project(stride VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Portable by default: robots run AVX2 and ARM. Wider paths (AVX-512) are
# chosen at run time by the code that has them, never by this flag.
option(STRIDE_NATIVE "Compile for the build machine's CPU (-march=native)" OFF)
option(STRIDE_WERROR "Treat compiler warnings as errors" OFF)
add_compile_options(-Wall -Wextra)
if(STRIDE_WERROR)
  add_compile_options(-Werror)
endif()
if(STRIDE_NATIVE)
  add_compile_options(-march=native)
endif()

# The Python interpreter that has the project's Python packages (numpy,
# torch): Debian's, which may not be the first python3 on PATH.
find_program(STRIDE_PYTHON_CANDIDATE_SYSTEM python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(STRIDE_PYTHON_CANDIDATE_PATH python3)
set(STRIDE_PYTHON "")
foreach(candidate ${STRIDE_PYTHON_CANDIDATE_SYSTEM} ${STRIDE_PYTHON_CANDIDATE_PATH})
  if(NOT STRIDE_PYTHON AND candidate)
    execute_process(COMMAND ${candidate} -c "import numpy" RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
    if(rc EQUAL 0)
      set(STRIDE_PYTHON ${candidate})
    endif()
  endif()
endforeach()
message(STATUS "stride: Python with numpy: ${STRIDE_PYTHON}")

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
# Sanitizer builds (STRIDE_SANITIZE, STRIDE_FUZZ): before any target exists.
include(StrideSanitizers)
include(StrideOpenCV)
# Shared libraries, install rules and rpaths of the installed package (cmake --install).
include(StrideLibrary)

# Dependencies used by several modules, found once so their targets are visible everywhere.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)

set(STRIDE_MODULES core terrain mapping datagen inference planner navigation)
foreach(module ${STRIDE_MODULES})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()

add_subdirectory(apps)
add_subdirectory(python)  # the `stride` Python module (pybind11)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

stride_install_package()

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
  add_subdirectory(fuzz)  # the fuzz targets, and their corpus replays as tests
endif()
