
configure_file(include/stride/core/version.h.in
  ${CMAKE_CURRENT_BINARY_DIR}/include/stride/core/version.h @ONLY)

add_library(stride_core
  src/atomic_file.cc
  src/config.cc
  src/error.cc
  src/progress.cc
  src/random.cc
  src/robot.cc
)
add_library(stride::core ALIAS stride_core)
target_include_directories(stride_core PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/include
  ${CMAKE_CURRENT_BINARY_DIR}/include)
target_link_libraries(stride_core PUBLIC Eigen3::Eigen yaml-cpp)
