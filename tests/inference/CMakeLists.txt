stride_add_test(inference_test
  SOURCES safetensors_test.cc cost_model_test.cc model_limits_test.cc thread_pool_test.cc
    kernels_test.cc
  LIBS stride::inference stride::terrain nlohmann_json::nlohmann_json)
# Tests of the engine's internals (kernels, thread pool) include its private headers.
target_include_directories(inference_test PRIVATE ${PROJECT_SOURCE_DIR}/inference/src)

# The map pass of a scrolled, partly changed map (CostModel::UpdateFeatures), on the shipped weights.
stride_add_test(incremental_map_pass_test
  SOURCES incremental_map_pass_test.cc
  LIBS stride::inference)
