# stride as a library: shared libraries, and the installed CMake package
# (find_package(stride CONFIG) -> stride::core, config, terrain, mapping, datagen,
# inference, planner, navigation). Each shared library lists only its own public
# dependencies in its link interface; private ones (Bullet, FCL, Ceres,
# OpenCV, libzip) stay inside it.

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(BUILD_SHARED_LIBS
  "Build stride's libraries shared (needed by cmake --install and the Python module)" ON)
if(BUILD_SHARED_LIBS AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # With -fPIC GCC assumes any exported function may be replaced at run time
  # and stops inlining calls within a library; stride never relies on that.
  add_compile_options(-fno-semantic-interposition)
endif()

# stride_relative_rpath(VAR FROM_DIR): $ORIGIN-relative path from an
# installed directory (relative to the prefix) to the library directory, so a
# moved install tree still finds its libraries.
function(stride_relative_rpath var from_dir)
  file(RELATIVE_PATH rel /prefix/${from_dir} /prefix/${CMAKE_INSTALL_LIBDIR})
  if(rel STREQUAL "")
    set(${var} "$ORIGIN" PARENT_SCOPE)
  else()
    set(${var} "$ORIGIN/${rel}" PARENT_SCOPE)
  endif()
endfunction()

# Installs the libraries, their headers under include/stride/, the CMake
# package, the `stride` program and the shipped weights and configs
# (share/stride/). Called once every target exists.
function(stride_install_package)
  if(NOT BUILD_SHARED_LIBS)
    message(STATUS "stride: static libraries: no install rules (their link interface would drag every private dependency along)")
    return()
  endif()
  set(targets stride_core stride_config stride_terrain stride_mapping stride_datagen stride_inference
    stride_planner stride_navigation)
  stride_relative_rpath(lib_rpath ${CMAKE_INSTALL_LIBDIR})
  stride_relative_rpath(bin_rpath ${CMAKE_INSTALL_BINDIR})
  set_target_properties(${targets} PROPERTIES
    INSTALL_RPATH "${lib_rpath}"
    VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
  install(TARGETS ${targets} EXPORT stride-targets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  foreach(module core terrain mapping datagen inference planner navigation)
    install(DIRECTORY ${PROJECT_SOURCE_DIR}/${module}/include/stride
      DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
  endforeach()
  install(FILES ${PROJECT_BINARY_DIR}/core/include/stride/core/version.h
    DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/stride/core)

  set(package_dir ${CMAKE_INSTALL_LIBDIR}/cmake/stride)
  install(EXPORT stride-targets NAMESPACE stride:: DESTINATION ${package_dir}
    FILE strideTargets.cmake)
  set(STRIDE_DATA_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/stride)
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/strideConfig.cmake.in
    ${PROJECT_BINARY_DIR}/package/strideConfig.cmake
    INSTALL_DESTINATION ${package_dir}
    PATH_VARS STRIDE_DATA_INSTALL_DIR)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/package/strideConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/package/strideConfig.cmake
    ${PROJECT_BINARY_DIR}/package/strideConfigVersion.cmake DESTINATION ${package_dir})

  set_target_properties(stride PROPERTIES INSTALL_RPATH "${bin_rpath}")
  install(TARGETS stride RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  # The data a user points the library at: shipped networks, robot, defaults.
  file(GLOB shipped_weights ${PROJECT_SOURCE_DIR}/weights/*.safetensors)
  install(FILES ${shipped_weights} DESTINATION ${STRIDE_DATA_INSTALL_DIR}/weights)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/configs/ DESTINATION ${STRIDE_DATA_INSTALL_DIR}/configs)
endfunction()
