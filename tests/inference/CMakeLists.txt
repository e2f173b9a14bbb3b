stride_add_test(inference_test
  SOURCES safetensors_test.cc cost_model_test.cc model_limits_test.cc thread_pool_test.cc
    kernels_test.cc
  LIBS stride::inference stride::terrain nlohmann_json::nlohmann_json)
# Tests of the engine's internals (kernels, thread pool) include its private headers.
target_include_directories(inference_test PRIVATE ${PROJECT_SOURCE_DIR}/inference/src)

# The fuzz target of the safetensors reader and model loader (fuzz/), built
# with AddressSanitizer and UBSan and driven by the standalone random mutator
# for 20 s. A libFuzzer build is described in fuzz/safetensors_fuzz.cc.
add_executable(inference_fuzz
  ${PROJECT_SOURCE_DIR}/fuzz/safetensors_fuzz.cc
  ${PROJECT_SOURCE_DIR}/fuzz/standalone_driver.cc)
target_link_libraries(inference_fuzz PRIVATE stride::inference)
target_compile_options(inference_fuzz PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all)
target_link_options(inference_fuzz PRIVATE -fsanitize=address,undefined)
add_test(NAME inference.fuzz COMMAND inference_fuzz --seconds 20 --seed 7)
set_tests_properties(inference.fuzz PROPERTIES TIMEOUT 120)
