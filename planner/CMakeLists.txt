# planner: map processing, reachability (FCL as the reference), sampling, graph, search, refinement.
# FCL is private to this module (only reachability.cc includes it).
find_package(fcl REQUIRED)
find_package(Ceres REQUIRED)
find_package(Threads REQUIRED)  # a warm replan checks vertices on two threads
stride_find_opencv(core imgproc)

add_library(stride_planner
  src/map_processing.cc
  src/motion_cost.cc
  src/plan_query.cc
  src/planner.cc
  src/sampling.cc
  src/pose_lifting.cc
  src/reachability.cc
)
add_library(stride::planner ALIAS stride_planner)
set_target_properties(stride_planner PROPERTIES EXPORT_NAME planner)
target_include_directories(stride_planner PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(stride_planner
  PUBLIC stride::core stride::config stride::terrain stride::mapping stride::inference Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE fcl Ceres::ceres Threads::Threads stride::opencv_core stride::opencv_imgproc)
