// AVX-512F kernels plus AVX512-BF16 dot products (KernelTable::conv_bf16):
// the fp32 kernels are those of kernels_avx512.cc, same body and same bits.
#define STRIDE_KERNEL_NS avx512bf16_isa
#define STRIDE_KERNEL_NAME "avx512"
#define STRIDE_VECTOR_BYTES 64
#define STRIDE_NC 8
#define STRIDE_NP 3
#include "kernels_impl.inc"

namespace stride::inference::kernels {
const KernelTable& Avx512Bf16Kernels() { return avx512bf16_isa::Table(); }
}  // namespace stride::inference::kernels
