# navigation: the closed loop (DESIGN.md, "Closed loop"): plan once with one
# of the named planner configurations, then walk the path in the simulation
# with datagen's path follower. Above both datagen and planner, which never
# reach each other.
add_library(stride_navigation
  src/navigate.cc
  src/course_bench.cc
)
add_library(stride::navigation ALIAS stride_navigation)
set_target_properties(stride_navigation PROPERTIES EXPORT_NAME navigation)
target_include_directories(stride_navigation PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(stride_navigation
  PUBLIC stride::core stride::terrain stride::datagen stride::planner nlohmann_json::nlohmann_json)
