# mapping: point clouds to height maps (paper, "Height Map Processing"): a
# simulated depth sensor's rays on a height map (with an optional ceiling),
# point-cloud files, and the cloud-to-map step with the rising ceiling-point
# filter and virtual surfaces. Depends on core and terrain only.
add_library(stride_mapping
  src/point_cloud.cc
  src/cloud_mapper.cc
  src/raycast.cc
  src/depth_sensor.cc
)
add_library(stride::mapping ALIAS stride_mapping)
set_target_properties(stride_mapping PROPERTIES EXPORT_NAME mapping)
target_include_directories(stride_mapping PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(stride_mapping
  PUBLIC stride::core stride::config stride::terrain Eigen3::Eigen)
