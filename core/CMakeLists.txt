
configure_file(include/stride/core/version.h.in
  ${CMAKE_CURRENT_BINARY_DIR}/include/stride/core/version.h @ONLY)

# stride::core: errors, random streams, progress, atomic files, angles. The
# standard library only, so the engine (stride::inference) can build on it
# without pulling in a YAML parser.
add_library(stride_core
  src/atomic_file.cc
  src/error.cc
  src/parallel.cc
  src/progress.cc
  src/random.cc
  src/statistics.cc
)
add_library(stride::core ALIAS stride_core)
set_target_properties(stride_core PROPERTIES EXPORT_NAME core)
target_include_directories(stride_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)

# stride::config: the strict YAML configuration (config.h) and the robot file
# read through it (robot.h); config.h shows yaml-cpp's node type, so yaml-cpp
# is public here.
add_library(stride_config
  src/config.cc
  src/robot.cc
)
add_library(stride::config ALIAS stride_config)
set_target_properties(stride_config PROPERTIES EXPORT_NAME config)
target_link_libraries(stride_config PUBLIC stride::core Eigen3::Eigen yaml-cpp)
