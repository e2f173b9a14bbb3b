# stride::inference: tensors, layers, safetensors reader, model graph, CostModel.
# Depends on Eigen (and core's error types) only, so a robot can embed it.
#
# Portable by default: the compute kernels are compiled three times, for the
# build's baseline ISA, for x86-64 AVX2+FMA and for AVX-512F, and chosen at
# run time (STRIDE_INFERENCE_ISA=generic|avx2|avx512 forces one). A fourth
# unit adds AVX512-BF16 dot products, used when bf16 precision is asked for.

find_package(Threads REQUIRED)

add_library(stride_inference
  src/safetensors.cc
  src/arch.cc
  src/kernels_generic.cc
  src/kernel_dispatch.cc
  src/thread_pool.cc
  src/graph_compiler.cc
  src/fft_conv.cc
  src/executor.cc
  src/cost_model.cc
  src/incremental.cc
)
add_library(stride::inference ALIAS stride_inference)
set_target_properties(stride_inference PROPERTIES EXPORT_NAME inference)
target_include_directories(stride_inference PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(stride_inference
  PUBLIC stride::core Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads)

# No floating-point contraction anywhere in the engine: whether a compiler
# fuses a * b + c into one FMA depends on the compiler, its optimisation level
# and the sanitizers, so paths written alike (the batched and the single-edge
# query) could round differently. The kernels write the FMAs they mean
# (MulAdd in kernels_impl.inc); the engine's numbers then depend only on the
# kernel unit chosen, not on how it was compiled.
target_compile_options(stride_inference PRIVATE -ffp-contract=off)

if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  target_sources(stride_inference PRIVATE src/kernels_avx2.cc src/kernels_avx512.cc
    src/kernels_avx512bf16.cc)
  target_compile_definitions(stride_inference PRIVATE STRIDE_INFERENCE_X86=1)
  set_source_files_properties(src/kernels_avx2.cc PROPERTIES
    COMPILE_OPTIONS "-mavx2;-mfma")
  set_source_files_properties(src/kernels_avx512.cc PROPERTIES
    COMPILE_OPTIONS "-mavx512f;-mavx2;-mfma")
  # Used only where cpuid and XCR0 say AVX512-BF16 (Options::precision "bf16").
  set_source_files_properties(src/kernels_avx512bf16.cc PROPERTIES
    COMPILE_OPTIONS "-mavx512f;-mavx512bw;-mavx512bf16;-mavx2;-mfma")
endif()
