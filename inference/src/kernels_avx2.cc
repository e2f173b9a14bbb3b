// x86-64-v3 kernels: AVX2 + FMA, 8 floats per vector, 16 registers.
#define STRIDE_KERNEL_NS avx2_isa
#define STRIDE_KERNEL_NAME "avx2"
#define STRIDE_VECTOR_BYTES 32
#define STRIDE_NC 4
#define STRIDE_NP 3
#include "kernels_impl.inc"

namespace stride::inference::kernels {
const KernelTable& Avx2Kernels() { return avx2_isa::Table(); }
}  // namespace stride::inference::kernels
