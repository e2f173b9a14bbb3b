// Body of the compute kernels; included by one translation unit per
// instruction set with STRIDE_KERNEL_NS, STRIDE_VECTOR_BYTES, STRIDE_NC and
// STRIDE_NP defined. GCC/Clang vector extensions compile to the widest vectors
// the unit's flags allow (SSE2/NEON, AVX2, AVX-512), so there is one body.

#include <algorithm>

#include "kernels.h"

namespace stride::inference::kernels::STRIDE_KERNEL_NS {
namespace {

// Alignment 4 makes every load and store an unaligned one; may_alias lets a
// Vec read floats.
typedef float Vec __attribute__((vector_size(STRIDE_VECTOR_BYTES), aligned(4), may_alias));
constexpr int kLanes = STRIDE_VECTOR_BYTES / 4;

inline Vec Load(const float* p) { return *reinterpret_cast<const Vec*>(p); }
inline void Store(float* p, Vec v) { *reinterpret_cast<Vec*>(p) = v; }
// x - 0 is x for every x (-0 and NaN included), so this folds to a broadcast.
inline Vec Splat(float x) { return x - Vec{}; }

// NC output channels (a slice of one packed block starting at channel c0)
// times NP vectors of pixels, accumulated in registers.
template <int NC, int NP>
inline void ConvTile(const ConvArgs& a, int block, int c0, std::int64_t p) noexcept {
  Vec acc[NC][NP];
  const float* bias = a.bias + block * kBlock + c0;
  for (int c = 0; c < NC; ++c)
    for (int j = 0; j < NP; ++j) acc[c][j] = Splat(bias[c]);
  const float* w = a.weights + static_cast<std::int64_t>(block) * a.in_channels * a.num_taps * kBlock + c0;
  for (int ci = 0; ci < a.in_channels; ++ci) {
    const float* src = a.in + ci * a.in_plane + p;
    for (int t = 0; t < a.num_taps; ++t, w += kBlock) {
      const float* s = src + a.taps[t];
      Vec x[NP];
      for (int j = 0; j < NP; ++j) x[j] = Load(s + j * kLanes);
      for (int c = 0; c < NC; ++c) {
        const Vec b = Splat(w[c]);
        for (int j = 0; j < NP; ++j) acc[c][j] += x[j] * b;
      }
    }
  }
  float* dst = a.out + static_cast<std::int64_t>(block * kBlock + c0) * a.out_plane + p;
  const Vec zero{};
  const Vec slope = Splat(a.slope);
  for (int c = 0; c < NC; ++c) {
    for (int j = 0; j < NP; ++j) {
      Vec v = acc[c][j];
      if (a.epilogue == Epilogue::kRelu) {
        v = v > zero ? v : zero;
      } else if (a.epilogue == Epilogue::kLeakyRelu) {
        v = v > zero ? v : v * slope;
      }
      Store(dst + c * a.out_plane + j * kLanes, v);
    }
  }
}

void Conv(const ConvArgs& a, std::int64_t p_begin, std::int64_t p_end) noexcept {
  constexpr int kPix = STRIDE_NP * kLanes;
  // Pixel chunks outside, channel blocks inside: a chunk of every input plane
  // stays in L2 while all output channels are computed from it.
  constexpr std::int64_t kChunk = kPix * 32;
  for (std::int64_t chunk = p_begin; chunk < p_end; chunk += kChunk) {
    const std::int64_t chunk_end = std::min(p_end, chunk + kChunk);
    for (int block = 0; block < a.blocks; ++block) {
      for (std::int64_t p = chunk; p < chunk_end; p += kPix) {
        for (int c0 = 0; c0 < kBlock; c0 += STRIDE_NC) ConvTile<STRIDE_NC, STRIDE_NP>(a, block, c0, p);
      }
    }
  }
}

}  // namespace

const KernelTable& Table() {
  static const KernelTable table{STRIDE_KERNEL_NAME, &Conv, STRIDE_NP * kLanes};
  return table;
}

}  // namespace stride::inference::kernels::STRIDE_KERNEL_NS
