#pragma once

// Large stride-1 convolutions (9x9 and up) as overlap-save FFT convolution on
// 32 x 32 tiles; see fft_conv.cc.

#include <cstdint>

#include "graph.h"
#include "kernels.h"

namespace stride::inference {

inline constexpr int kFftN = 32;                 ///< tile side
inline constexpr int kFftBinsJ = kFftN / 2 + 1;  ///< 17 column bins (real input)
inline constexpr int kFftBins = kFftN * kFftBinsJ;
/// Smallest kernel side that runs as an FFT convolution.
inline constexpr int kFftMinKernel = 9;

/// Whether `st` runs as an FFT convolution (when `allowed`).
bool UseFft(const Step& st, bool allowed);
/// Per-bin weight matrices of `st` (from st.weights, before packing).
void PrepareFft(Step& st);
/// st.fft_weights as bf16 pairs of input channels (Step::fft_weights_bf16).
void PrepareFftBf16(Step& st);
/// The convolution of `x` by FFT into value `id` of `ws`, or into `sink`
/// as [c][h][w] when given (Workspace::Impl::sink); `bf16`: the per-bin
/// products in bf16 (kt.conv_bf16, st.fft_weights_bf16).
void RunFftConv(const Step& st, const Image& x, Image& out, Workspace::Impl& ws, int id,
                const kernels::KernelTable& kt, int threads, bool bf16,
                std::vector<float>* sink = nullptr);

/// `v` (a std::vector<float> or a Workspace::Impl::LargeBuffer) grown to at
/// least `floats` floats.
template <typename Vector>
float* Scratch(Vector& v, std::int64_t floats);

}  // namespace stride::inference
