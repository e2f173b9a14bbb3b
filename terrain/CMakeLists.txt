# libzip via pkg-config: Debian 12's libzip CMake config also demands the
# zipcmp tools, which live in another package.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
stride_find_opencv(core imgproc imgcodecs)

add_library(stride_terrain
  src/feature_window.cc
  src/footprint.cc
  src/height_map.cc
  src/map_io.cc
  src/npz.cc
  src/render.cc
  src/terrain_generator.cc
)
add_library(stride::terrain ALIAS stride_terrain)
set_target_properties(stride_terrain PROPERTIES EXPORT_NAME terrain)
target_include_directories(stride_terrain PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(stride_terrain
  PUBLIC stride::core stride::config Eigen3::Eigen
  PRIVATE PkgConfig::LIBZIP stride::opencv_core stride::opencv_imgproc stride::opencv_imgcodecs)
