# cmake -DBUILD_DIR=... -DPREFIX=... -P install_tree.cmake
# Installs the build into PREFIX/staging, moves it to PREFIX/moved and checks
# that nothing in it still names the staging path (the package is relocatable).
file(REMOVE_RECURSE ${PREFIX})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${PREFIX}/staging
  RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc})")
endif()
file(RENAME ${PREFIX}/staging ${PREFIX}/moved)
file(GLOB_RECURSE files ${PREFIX}/moved/*)
foreach(f ${files})
  file(STRINGS ${f} hits REGEX "${PREFIX}/staging" LIMIT_COUNT 1)
  if(hits)
    message(FATAL_ERROR "${f} names the install prefix it was installed to: not relocatable")
  endif()
endforeach()
foreach(need include/stride/inference/cost_model.h include/stride/core/version.h
             lib/cmake/stride/strideConfig.cmake lib/cmake/stride/strideConfigVersion.cmake
             share/stride/weights/motion_cost.safetensors share/stride/configs/robots/anymal_c.yaml)
  if(NOT EXISTS ${PREFIX}/moved/${need})
    message(FATAL_ERROR "not installed: ${need}")
  endif()
endforeach()
list(LENGTH files n)
message(STATUS "installed ${n} files, relocated to ${PREFIX}/moved")
