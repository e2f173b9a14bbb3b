// AVX-512F kernels: 16 floats per vector, 32 registers.
#define STRIDE_KERNEL_NS avx512_isa
#define STRIDE_KERNEL_NAME "avx512"
#define STRIDE_VECTOR_BYTES 64
#define STRIDE_NC 8
#define STRIDE_NP 3
#include "kernels_impl.inc"

namespace stride::inference::kernels {
const KernelTable& Avx512Kernels() { return avx512_isa::Table(); }
}  // namespace stride::inference::kernels
