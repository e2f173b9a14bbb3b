# Sanitizer builds (scripts/build.sh asan-ubsan|tsan), chosen by STRIDE_SANITIZE:
#
#   asan-ubsan  AddressSanitizer + UndefinedBehaviorSanitizer over every target,
#               the libraries included; any UB report is an error
#               (-fno-sanitize-recover=all). With STRIDE_FUZZ=ON (Clang) the
#               same objects also carry libFuzzer's coverage instrumentation
#               (-fsanitize=fuzzer-no-link) and fuzz/ adds one libFuzzer target
#               per file reader, so one build serves the test suite and the
#               fuzzers.
#   tsan        ThreadSanitizer over every target.
#
# Both compile at -O1 with line tables (readable reports, tolerable speed) and
# build static libraries: nothing to find at run time, and no Python module
# (its interpreter is not instrumented) or install tests.

set(STRIDE_SANITIZE "" CACHE STRING "Sanitizer build: empty, asan-ubsan or tsan")
set_property(CACHE STRIDE_SANITIZE PROPERTY STRINGS "" asan-ubsan tsan)
option(STRIDE_FUZZ "Build the libFuzzer targets of fuzz/ (Clang with STRIDE_SANITIZE=asan-ubsan)" OFF)

# Per-test time limit of the GoogleTest suites (stride_add_test): sanitizers
# slow the physics tests several-fold.
set(STRIDE_TEST_TIMEOUT 300)

if(STRIDE_SANITIZE STREQUAL "")
  if(STRIDE_FUZZ)
    message(FATAL_ERROR "STRIDE_FUZZ=ON needs STRIDE_SANITIZE=asan-ubsan")
  endif()
  return()
endif()

if(STRIDE_SANITIZE STREQUAL "asan-ubsan")
  set(stride_sanitize_flags -fsanitize=address,undefined -fno-sanitize-recover=all)
elseif(STRIDE_SANITIZE STREQUAL "tsan")
  set(stride_sanitize_flags -fsanitize=thread)
else()
  message(FATAL_ERROR "STRIDE_SANITIZE: expected asan-ubsan or tsan, got '${STRIDE_SANITIZE}'")
endif()

if(STRIDE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "STRIDE_FUZZ=ON needs Clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  if(NOT STRIDE_SANITIZE STREQUAL "asan-ubsan")
    message(FATAL_ERROR "STRIDE_FUZZ=ON needs STRIDE_SANITIZE=asan-ubsan")
  endif()
  # Coverage counters and comparison hooks in every object; only the fuzz
  # targets link libFuzzer itself (-fsanitize=fuzzer), the tests get the
  # sanitizer runtime's no-op hooks.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

add_compile_options(${stride_sanitize_flags} -O1 -gline-tables-only -fno-omit-frame-pointer)
add_link_options(${stride_sanitize_flags})
set(BUILD_SHARED_LIBS OFF CACHE BOOL "" FORCE)
set(STRIDE_TEST_TIMEOUT 900)
message(STATUS "stride: sanitizer build ${STRIDE_SANITIZE} (static libraries, -O1; libFuzzer targets: ${STRIDE_FUZZ})")
