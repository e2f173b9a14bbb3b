# Fuzz targets, one per file reader (fuzz/README.md):
#   safetensors  weights: safetensors + stride.arch + the load-time self-check
#   npz          .npy arrays and .npz map files
#   dataset      a dataset directory: manifest.json + a chunk
#   yaml         robot, terrain, rollout, planner and datagen configs
#   pcd          point clouds (.pcd ascii/binary, .npy) and the cloud-to-map step
#
# Every build gets fuzz_<target>_replay (standalone_driver.cc: any compiler),
# registered as the CTest test fuzz.<target>: it replays the committed corpus
# (fuzz/corpus/<target>) and the regression inputs (tests/regressions/<target>),
# then mutates them for a few seconds. The sanitizers come from the build: in
# the asan-ubsan build everything is instrumented; in the plain build nothing
# is. (An instrumented harness over plain libraries is unsound: Eigen picks
# another allocator under __SANITIZE_ADDRESS__, so a HeightMap made in the
# library and freed in the harness is reported as a heap overflow.)
#
# With STRIDE_FUZZ=ON (Clang, STRIDE_SANITIZE=asan-ubsan) each also gets
# fuzz_<target>, a coverage-guided libFuzzer binary over the same, fully
# sanitized, library code (scripts/fuzz.sh runs them).

set(stride_fuzz_targets safetensors npz dataset yaml pcd)
set(stride_fuzz_libs_safetensors stride::inference)
set(stride_fuzz_libs_npz stride::terrain)
set(stride_fuzz_libs_dataset stride::datagen stride::terrain)
set(stride_fuzz_libs_yaml stride::config stride::terrain stride::datagen stride::planner)
set(stride_fuzz_libs_pcd stride::mapping)
# Seconds of mutation after the replay, per test.
set(stride_fuzz_seconds_safetensors 20)
set(stride_fuzz_seconds_npz 10)
set(stride_fuzz_seconds_dataset 10)
set(stride_fuzz_seconds_yaml 10)
set(stride_fuzz_seconds_pcd 10)

foreach(target ${stride_fuzz_targets})
  set(harness ${CMAKE_CURRENT_SOURCE_DIR}/${target}_fuzz.cc)
  set(libs ${stride_fuzz_libs_${target}})

  add_executable(fuzz_${target}_replay ${harness} ${CMAKE_CURRENT_SOURCE_DIR}/standalone_driver.cc)
  target_link_libraries(fuzz_${target}_replay PRIVATE ${libs})
  target_compile_definitions(fuzz_${target}_replay PRIVATE STRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set(inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
  if(EXISTS ${PROJECT_SOURCE_DIR}/tests/regressions/${target})
    list(APPEND inputs ${PROJECT_SOURCE_DIR}/tests/regressions/${target})
  endif()
  add_test(NAME fuzz.${target}
    COMMAND fuzz_${target}_replay --seconds ${stride_fuzz_seconds_${target}} --seed 7 ${inputs})
  set_tests_properties(fuzz.${target} PROPERTIES TIMEOUT ${STRIDE_TEST_TIMEOUT})

  if(STRIDE_FUZZ)
    add_executable(fuzz_${target} ${harness})
    target_link_libraries(fuzz_${target} PRIVATE ${libs})
    target_compile_definitions(fuzz_${target} PRIVATE STRIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()
