#include <cmath>
#include <cstdlib>
#include <string>

#include "kernels.h"
#include "stride/core/error.h"

namespace stride::inference::kernels {

float ActivateScalar(Epilogue epilogue, float alpha, float x) noexcept {
  switch (epilogue) {
    case Epilogue::kNone:
      return x;
    case Epilogue::kRelu:
      return x > 0.0f ? x : 0.0f;
    case Epilogue::kLeakyRelu:
      return x > 0.0f ? x : alpha * x;
    case Epilogue::kElu:
      return x > 0.0f ? x : alpha * std::expm1(x);
    case Epilogue::kSigmoid:
      return 1.0f / (1.0f + std::exp(-x));
    case Epilogue::kSoftplus:
      return x > 20.0f ? x : std::log1p(std::exp(x));  // PyTorch's threshold
    case Epilogue::kTanh:
      return std::tanh(x);
  }
  return x;
}

namespace {

struct CpuFeatures {
  bool avx2{false};
  bool avx512{false};
};

// Asked of the CPU once per process.
const CpuFeatures& Cpu() {
  static const CpuFeatures cpu = [] {
    CpuFeatures c;
#if defined(STRIDE_INFERENCE_X86)
    __builtin_cpu_init();
    c.avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    c.avx512 = c.avx2 && __builtin_cpu_supports("avx512f");
#endif
    return c;
  }();
  return cpu;
}

}  // namespace

const KernelTable& SelectKernels(const std::string& isa) {
  const char* forced = std::getenv("STRIDE_INFERENCE_ISA");
  const std::string want = !isa.empty() ? isa : forced != nullptr ? forced : "";
#if defined(STRIDE_INFERENCE_X86)
  const CpuFeatures& cpu = Cpu();
  if (want.empty())
    return cpu.avx512 ? Avx512Kernels() : cpu.avx2 ? Avx2Kernels() : GenericKernels();
  if (want == "avx512") {
    if (!cpu.avx512) STRIDE_THROW_INPUT("STRIDE_INFERENCE_ISA=avx512: this CPU has no AVX-512F");
    return Avx512Kernels();
  }
  if (want == "avx2") {
    if (!cpu.avx2) STRIDE_THROW_INPUT("STRIDE_INFERENCE_ISA=avx2: this CPU has no AVX2+FMA");
    return Avx2Kernels();
  }
#else
  (void)Cpu();
  if (want.empty()) return GenericKernels();
#endif
  if (want == "generic") return GenericKernels();
  STRIDE_THROW_INPUT("inference ISA (STRIDE_INFERENCE_ISA): expected generic, avx2 or avx512, got '"
                     << want << "'");
}

}  // namespace stride::inference::kernels
