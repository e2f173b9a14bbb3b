# Imported targets for the few OpenCV modules stride uses, found from
# Debian's per-module -dev packages (libopencv-core-dev, -imgproc-dev, ...),
# which install headers and libraries but no OpenCVConfig.cmake.
#
#   stride_find_opencv(core imgproc imgcodecs)  ->  stride::opencv_core, ...
function(stride_find_opencv)
  find_path(STRIDE_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  foreach(module ${ARGN})
    if(NOT TARGET stride::opencv_${module})
      find_library(STRIDE_OPENCV_${module}_LIBRARY opencv_${module} REQUIRED)
      add_library(stride::opencv_${module} UNKNOWN IMPORTED GLOBAL)
      set_target_properties(stride::opencv_${module} PROPERTIES
        IMPORTED_LOCATION ${STRIDE_OPENCV_${module}_LIBRARY}
        INTERFACE_INCLUDE_DIRECTORIES ${STRIDE_OPENCV_INCLUDE_DIR})
    endif()
  endforeach()
endfunction()
