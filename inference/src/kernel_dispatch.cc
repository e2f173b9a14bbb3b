#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#if defined(STRIDE_INFERENCE_X86)
#include <cpuid.h>
#endif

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
  bool avx512_bf16{false};  ///< AVX512-BF16 (and BW), the OS saving ZMM state
  bool amx_bf16{false};     ///< AMX-BF16 tiles, the OS saving tile state
};

#if defined(STRIDE_INFERENCE_X86)
// XCR0: which register states the OS saves on a context switch (the CPU
// may have an extension the OS does not enable).
std::uint64_t OsSavedState() {
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid(1, &a, &b, &c, &d) || !(c & (1u << 27))) return 0;  // no OSXSAVE
  std::uint32_t lo = 0, hi = 0;
  __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
  return (std::uint64_t{hi} << 32) | lo;
}
#endif

// Asked of the CPU once per process.
const CpuFeatures& Cpu() {
  static const CpuFeatures cpu = [] {
    CpuFeatures c;
#if defined(STRIDE_INFERENCE_X86)
    __builtin_cpu_init();
    c.avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    c.avx512 = c.avx2 && __builtin_cpu_supports("avx512f");
    unsigned a = 0, b = 0, ecx = 0, edx = 0;
    const std::uint64_t xcr0 = OsSavedState();
    const bool zmm_saved = (xcr0 & 0xE6) == 0xE6;          // SSE, AVX, opmask, ZMM 0-31
    const bool tiles_saved = (xcr0 & 0x60000) == 0x60000;  // XTILECFG, XTILEDATA
    if (__get_cpuid_count(7, 0, &a, &b, &ecx, &edx)) {
      const bool bw = b & (1u << 30);
      c.amx_bf16 = tiles_saved && (edx & (1u << 22)) && (edx & (1u << 24));
      unsigned a1 = 0, b1 = 0, c1 = 0, d1 = 0;
      if (a >= 1 && __get_cpuid_count(7, 1, &a1, &b1, &c1, &d1))
        c.avx512_bf16 = c.avx512 && zmm_saved && bw && (a1 & (1u << 5));
    }
#endif
    return c;
  }();
  return cpu;
}

}  // namespace

std::uint16_t ToBf16(float x) noexcept {
  std::uint32_t u = 0;
  std::memcpy(&u, &x, sizeof u);
  if ((u & 0x7fffffffu) > 0x7f800000u)
    return static_cast<std::uint16_t>((u >> 16) | 0x40);  // quiet NaN
  u += 0x7fffu + ((u >> 16) & 1u);                        // to nearest, ties to the even bf16
  return static_cast<std::uint16_t>(u >> 16);
}

float FromBf16(std::uint16_t b) noexcept {
  const std::uint32_t u = std::uint32_t{b} << 16;
  float x = 0.0f;
  std::memcpy(&x, &u, sizeof x);
  return x;
}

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

PrecisionChoice SelectPrecision(const KernelTable& fp32, const std::string& precision) {
  PrecisionChoice p;
  p.kernels = &fp32;
  if (precision != "bf16") return p;
  const CpuFeatures& cpu = Cpu();
  const std::string amx = cpu.amx_bf16 ? " (this CPU has AMX-BF16 tiles, not implemented yet)" : "";
#if defined(STRIDE_INFERENCE_X86)
  if (cpu.avx512_bf16 && std::strcmp(fp32.name, Avx512Kernels().name) == 0) {
    p.kernels = &Avx512Bf16Kernels();
    p.bf16 = true;
    p.note = "avx512-bf16 dot products" + amx;
    return p;
  }
#endif
  p.note = !cpu.avx512_bf16 ? "bf16 asked, fp32 used: this CPU (or OS) has no AVX512-BF16" + amx
                            : std::string("bf16 asked, fp32 used: the ") + fp32.name +
                                  " kernels have no bf16 dot products";
  return p;
}

}  // namespace stride::inference::kernels
