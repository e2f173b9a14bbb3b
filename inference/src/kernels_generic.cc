// Portable kernels: 16-byte vectors (SSE2 on x86-64, NEON on ARM64).
#define STRIDE_KERNEL_NS generic_isa
#define STRIDE_KERNEL_NAME "generic"
#define STRIDE_VECTOR_BYTES 16
#if defined(__aarch64__)
#define STRIDE_NC 8  // 32 NEON registers: 24 accumulators fit
#else
#define STRIDE_NC 4  // 16 SSE registers
#endif
#define STRIDE_NP 3
#include "kernels_impl.inc"

namespace stride::inference::kernels {
const KernelTable& GenericKernels() { return generic_isa::Table(); }
}  // namespace stride::inference::kernels
