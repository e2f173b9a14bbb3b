# cmake -DSOURCE=examples/cpp -DBINARY=... -DPREFIX=<installed stride> -P build_example.cmake
# Configures, builds and runs the external example against an installed stride.
file(REMOVE_RECURSE ${BINARY})
foreach(step
    "${CMAKE_COMMAND};-S;${SOURCE};-B;${BINARY};-DCMAKE_PREFIX_PATH=${PREFIX};-DCMAKE_BUILD_TYPE=Release"
    "${CMAKE_COMMAND};--build;${BINARY};-j2"
    "${BINARY}/plan_example")
  execute_process(COMMAND ${step} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${step}")
  endif()
endforeach()
