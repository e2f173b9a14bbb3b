// A large stride-1 kernel (ArtPlanner's 15 x 15 layer, 82% of its FLOPs) runs
// as overlap-save FFT convolution on 32 x 32 tiles (18 x 18 outputs per tile
// for k = 15): ~9x fewer operations than the direct form. The forward and
// inverse column transforms and the forward row transform are FFTs
// (KernelTable::fft32, rfft32: 6x and 2.5x fewer operations than the DFT
// matrices); the products and the inverse row DFT (18 of 32 outputs) are
// matrix products done by the same vector kernel as the convolutions:
//   A  row FFT (32 real -> 17 complex) of every tile row,
//   B  column FFT (32-point complex) -> spectra X[bin][ci][tile]; A and B
//      run per pair of input channels and block of tiles, in cache,
//   C  per bin: Y[tile][co] = sum_ci conj(W[co][ci]) X[ci][tile], W's
//      spectrum stored once per bin as complex (computed at load in double),
//      two real products on it (real and imaginary parts of X),
//   D  inverse column FFT (only the 18 valid rows stored),
//   E  inverse real row DFT (only the 18 valid columns), then bias,
//      activation and scatter into the output; D and E run per tile and
//      group of 16 output channels, in cache.

#include "fft_conv.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <mutex>

#include "executor.h"
#include "thread_pool.h"

namespace stride::inference {

using kernels::kBlock;
using kernels::kSlack;

namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

// A row-major [rows][cols] matrix packed as the kernels' weights [block][col][8].
std::vector<float> PackMatrix(const std::vector<double>& a, int rows, int cols) {
  const int blocks = static_cast<int>(RoundUp(rows, kBlock) / kBlock);
  std::vector<float> p(static_cast<std::size_t>(blocks) * cols * kBlock, 0.0f);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      p[(static_cast<std::size_t>(r / kBlock) * cols + c) * kBlock + r % kBlock] =
          static_cast<float>(a[r * cols + c]);
  return p;
}

struct DftMatrices {
  int t{0};                 // valid outputs per tile side
  std::vector<float> irow;  // packed
  int irow_blocks;
};

// The inverse row DFT's matrix for output tile side t (depends on the kernel
// size only).
const DftMatrices& Dft(int t) {
  static std::mutex mutex;
  static std::map<int, std::unique_ptr<DftMatrices>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto& slot = cache[t];
  if (slot) return *slot;
  auto d = std::make_unique<DftMatrices>();
  d->t = t;
  const int n = kFftN;
  std::vector<double> irow(t * 2 * kFftBinsJ);
  // Inverse real row DFT from the 17 Hermitian bins, columns c < t, with 1/N^2.
  for (int c = 0; c < t; ++c)
    for (int j = 0; j < kFftBinsJ; ++j) {
      const double w = (j == 0 || j == n / 2 ? 1.0 : 2.0) / (double(n) * n);
      irow[c * 2 * kFftBinsJ + 2 * j] = w * std::cos(kTwoPi * j * c / n);
      irow[c * 2 * kFftBinsJ + 2 * j + 1] = -w * std::sin(kTwoPi * j * c / n);
    }
  d->irow = PackMatrix(irow, t, 2 * kFftBinsJ);
  d->irow_blocks = static_cast<int>(RoundUp(t, kBlock) / kBlock);
  slot = std::move(d);
  return *slot;
}

// Plane stride of the per-bin product's B operand and output ([2*cin] x [2*cout]).
// The weights' planes are packed tightly (reads past a plane's end land in the
// next plane or the bin's slack and only feed ignored outputs); the outputs'
// planes have room for a whole last pixel block.
std::int64_t FftWeightStride(const Step& st) { return RoundUp(2 * st.cout, 16); }
std::int64_t FftWeightBin(const Step& st) { return st.cin * FftWeightStride(st) + 64; }
std::int64_t FftProductStride(const Step& st) { return RoundUp(2 * st.cout + 64, 16); }
// The same per bin in bf16 pairs of input channels (words): half the planes.
std::int64_t FftWeightBinBf16(const Step& st) { return st.cin / 2 * FftWeightStride(st) + 64; }

}  // namespace

bool UseFft(const Step& st, bool allowed) {
  return allowed && st.kind == Kind::kConv && st.kh == st.kw && st.kh >= kFftMinKernel &&
         st.kh <= kFftN - 8 && st.sh == 1 && st.sw == 1 && st.dh == 1 && st.dw == 1 && st.ph == 0 &&
         st.pw == 0 && st.cin % 4 == 0;
}

// Per bin, conj(W) stored once as complex: [bin][ci][p = (part, co)] holds
// (Re W, -Im W) of W[co][ci] (half the bytes of the real 2x2 embedding; the
// product stage is bound by reading these, 17 MB for ArtPlanner's conv6).
void PrepareFft(Step& st) {
  const int n = kFftN, k = st.kh, cin = st.cin, cout = st.cout;
  const std::int64_t ps = FftWeightStride(st), bin_stride = FftWeightBin(st);
  st.fft_weights.assign(kFftBins * bin_stride + kSlack, 0.0f);
  std::vector<std::complex<double>> rows(k * kFftBinsJ), twiddle(n);
  for (int i = 0; i < n; ++i) twiddle[i] = std::polar(1.0, -kTwoPi * i / n);  // exp(-2 pi i i / n)
  for (int co = 0; co < cout; ++co)
    for (int ci = 0; ci < cin; ++ci) {
      const float* w = &st.weights[(static_cast<std::size_t>(co) * cin + ci) * k * k];
      for (int a = 0; a < k; ++a)
        for (int j = 0; j < kFftBinsJ; ++j) {
          std::complex<double> acc = 0.0;
          for (int b = 0; b < k; ++b) acc += double(w[a * k + b]) * twiddle[(j * b) % n];
          rows[a * kFftBinsJ + j] = acc;
        }
      for (int kr = 0; kr < n; ++kr)
        for (int j = 0; j < kFftBinsJ; ++j) {
          std::complex<double> acc = 0.0;
          for (int a = 0; a < k; ++a) acc += rows[a * kFftBinsJ + j] * twiddle[(kr * a) % n];
          float* m = &st.fft_weights[(kr * kFftBinsJ + j) * bin_stride];
          const float wr = static_cast<float>(acc.real()), wi = static_cast<float>(acc.imag());
          m[ci * ps + co] = wr;
          m[ci * ps + cout + co] = -wi;
        }
    }
}

void PrepareFftBf16(Step& st) {
  const std::int64_t ps = FftWeightStride(st), bin = FftWeightBin(st), bin2 = FftWeightBinBf16(st);
  st.fft_weights_bf16.assign(kFftBins * bin2 + kSlack, 0u);
  for (int f = 0; f < kFftBins; ++f)
    for (int ci = 0; ci < st.cin; ++ci)
      for (std::int64_t p = 0; p < ps; ++p)
        st.fft_weights_bf16[f * bin2 + ci / 2 * ps + p] |=
            std::uint32_t{kernels::ToBf16(st.fft_weights[f * bin + ci * ps + p])}
            << (16 * (ci % 2));
}

template <typename Vector>
float* Scratch(Vector& v, std::int64_t floats) {
  if (static_cast<std::int64_t>(v.size()) < floats) v.assign(floats, 0.0f);
  return v.data();
}
template float* Scratch(std::vector<float>&, std::int64_t);
template float* Scratch(Workspace::Impl::LargeBuffer&, std::int64_t);

void RunFftConv(const Step& st, const Image& x, Image& out, Workspace::Impl& ws, int id,
                const kernels::KernelTable& kt, int threads, bool bf16, std::vector<float>* sink) {
  const int n = kFftN, k = st.kh, t = n - k + 1, cin = st.cin, cout = st.cout;
  const int oh = x.h - k + 1, ow = x.w - k + 1;
  const int nty = (oh + t - 1) / t, ntx = (ow + t - 1) / t, tiles = nty * ntx;
  const DftMatrices& d = Dft(t);
  static const bool profile = std::getenv("STRIDE_INFERENCE_PROFILE") != nullptr;
  auto last = std::chrono::steady_clock::now();
  auto lap = [&](const char* what) {
    if (!profile) return;
    const auto now = std::chrono::steady_clock::now();
    std::fprintf(stderr, "[profile]   fft %-10s %8.3f ms\n", what,
                 1e3 * std::chrono::duration<double>(now - last).count());
    last = now;
  };
  // A and B, per pair of input channels and block of kBlock tiles, in
  // per-thread scratch that stays in L2 (before, each stage streamed buffers
  // of tens of MB through memory, which two threads share): the tiles
  // gathered as planes c (column in the tile) of lanes (r, channel, tile),
  // zeros past the image and in padding tiles; the row FFT over c; then per
  // column bin j the column FFT over r, lanes (channel, tile), written
  // straight into the product's operand: planes (part, kr), P = (j, tile
  // block, ci, tile % kBlock), so that stage C reads each bin's spectra in
  // place. Two channels make the lanes of one bin 16 floats in a row (a
  // whole vector of the widest kernels); UseFft asks cin % 4 == 0.
  const int tile_blocks = static_cast<int>(RoundUp(tiles, kBlock) / kBlock);
  const std::int64_t bin_x = static_cast<std::int64_t>(cin) * tile_blocks * kBlock;
  const std::int64_t pb = kFftBinsJ * bin_x, sb = RoundUp(pb + 64, 16);
  float* b_out = Scratch(ws.fb, 2 * n * sb + kSlack);
  constexpr int kPair = 2 * kBlock;  // lanes (channel, tile) of one bin
  // Lanes (r, channel, tile), each r's kPair lanes one float apart from the
  // next r's: planes 2 KB apart would put a tile row's 32 stores (and the
  // row FFT's 34) into two L1 sets; 2176 bytes spread them (the gather took
  // 4.6 ms instead of 0.8). The unused lanes are zeros.
  constexpr int kPoint = kPair + 1;
  constexpr std::int64_t kLanesAB = kFftN * kPoint;
  ws.fft_tiles.resize(threads);
  for (auto& v : ws.fft_tiles) Scratch(v, (n + 2 * kFftBinsJ) * kLanesAB + kSlack);
  ParallelForIndexed(
      threads, static_cast<std::int64_t>(cin / 2) * tile_blocks, 1,
      [&](std::int64_t lo_, std::int64_t hi_, int slot) {
        float* const rows = ws.fft_tiles[slot].data();
        float* const spectra = rows + n * kLanesAB;
        for (std::int64_t item = lo_; item < hi_; ++item) {
          const int ci0 = 2 * static_cast<int>(item / tile_blocks),
                    tb = static_cast<int>(item % tile_blocks);
          // Row by row of the tiles: the 32 lines that row r's lanes fill,
          // one per plane, stay in L1 until they are whole.
          for (int r = 0; r < n; ++r)
            for (int g = 0; g < 2; ++g)
              for (int l = 0; l < kBlock; ++l) {
                const int tile = tb * kBlock + l, ty = tile / ntx, tx = tile % ntx;
                const int row = ty * t + r;
                const int valid = tile < tiles && row < x.h ? std::clamp(x.w - tx * t, 0, n) : 0;
                float* dst = rows + r * kPoint + g * kBlock + l;
                if (valid > 0) {
                  const float* src =
                      x.data + (ci0 + g) * x.ps + static_cast<std::int64_t>(row) * x.rs + tx * t;
                  for (int c = 0; c < valid; ++c) dst[c * kLanesAB] = src[c];
                }
                for (int c = valid; c < n; ++c) dst[c * kLanesAB] = 0.0f;
              }
          kt.rfft32(rows, kLanesAB, spectra, kLanesAB, kLanesAB);
          // Bin j's real part is plane 2j, its imaginary part the next: 32
          // points kPoint lanes apart, as fft32 reads them.
          for (int j = 0; j < kFftBinsJ; ++j)
            kt.fft32(spectra + 2 * j * kLanesAB, kPoint,
                     b_out + j * bin_x + (static_cast<std::int64_t>(tb) * cin + ci0) * kBlock, sb,
                     kPair, false, n);
        }
      });
  lap("forward");
  // C: per bin, Y = conj(W) X. With M = [Re W, -Im W] (cin x 2 cout, stored
  // once), A = Re X . M and B = Im X . M are two real products on the same
  // M, and Re Y = A_re - B_im, Im Y = A_im + B_re, written straight into the
  // inverse column DFT's operand (D: planes (part, kr), P = (j, tile, co));
  // each bin fills its own part of it.
  const std::int64_t ps = FftProductStride(st), ybin = tile_blocks * kBlock * ps;
  const std::int64_t wps = FftWeightStride(st), wbin = FftWeightBin(st);
  const std::int64_t pd = static_cast<std::int64_t>(kFftBinsJ) * cout * tiles,
                     sd = RoundUp(pd + 64, 16);
  float* d_in = Scratch(ws.fa, 2 * n * sd + kSlack);
  ws.fft_pack.resize(threads);
  for (auto& v : ws.fft_pack) Scratch(v, 2 * ybin + kSlack);
  // bf16: each bin's spectra become pairs of input channels (the weights'
  // were made at load), [tile block][ci / 2][tile % 8] words.
  const std::int64_t pair_words = bin_x / 2;
  if (bf16) {
    ws.fft_pairs.resize(threads);
    for (auto& v : ws.fft_pairs)
      if (static_cast<std::int64_t>(v.size()) < 2 * pair_words) v.assign(2 * pair_words, 0u);
  }
  static const std::int64_t kTap0[1] = {0};
  static const std::vector<float> kZeros(64 * kBlock, 0.0f);
  ParallelForIndexed(threads, kFftBins, 1, [&](std::int64_t f0, std::int64_t f1, int slot) {
    float* const prod_a = ws.fft_pack[slot].data();
    float* const prod_b = prod_a + ybin;
    for (std::int64_t f = f0; f < f1; ++f) {
      if (f + 1 < f1) {  // the next bin's weights, on their way while this one runs
        const char* next =
            bf16 ? reinterpret_cast<const char*>(st.fft_weights_bf16.data() +
                                                 (f + 1) * FftWeightBinBf16(st))
                 : reinterpret_cast<const char*>(st.fft_weights.data() + (f + 1) * wbin);
        const std::int64_t bytes = (bf16 ? FftWeightBinBf16(st) : wbin) * 4;
        for (std::int64_t b = 0; b < bytes; b += 64) __builtin_prefetch(next + b);
      }
      const int kr = static_cast<int>(f / kFftBinsJ), j = static_cast<int>(f % kFftBinsJ);
      const float* packed_re = b_out + kr * sb + j * bin_x;
      const float* packed_im = b_out + (n + kr) * sb + j * bin_x;
      kernels::ConvArgs a;
      a.in = st.fft_weights.data() + f * wbin, a.in_plane = wps, a.in_channels = cin,
      a.taps = kTap0, a.num_taps = 1;
      a.bias = kZeros.data(), a.blocks = tile_blocks, a.out_plane = ps;
      a.channels =
          tiles;  // no padding tile of the last block computed, where the kernel can skip them
      if (bf16) {
        std::uint32_t* const pairs = ws.fft_pairs[slot].data();
        // [block][ci][8] floats: channels 2k and 2k + 1 of a block are 16 in a row.
        for (std::int64_t q = 0; q < pair_words; q += kBlock) {
          kt.pack_bf16_pairs(packed_re + 2 * q, packed_re + 2 * q + kBlock, kBlock, pairs + q);
          kt.pack_bf16_pairs(packed_im + 2 * q, packed_im + 2 * q + kBlock, kBlock,
                             pairs + pair_words + q);
        }
        a.in_pairs = st.fft_weights_bf16.data() + f * FftWeightBinBf16(st);
        a.weight_pairs = pairs, a.out = prod_a;
        kt.conv_bf16(a, 0, 2 * cout);
        a.weight_pairs = pairs + pair_words, a.out = prod_b;
        kt.conv_bf16(a, 0, 2 * cout);
      } else {
        a.weights = packed_re, a.out = prod_a;
        kt.conv(a, 0, 2 * cout);
        a.weights = packed_im, a.out = prod_b;
        kt.conv(a, 0, 2 * cout);
      }
      // Rows of the products in the order they come ([tile][co]): vector
      // copies, where transposing them to [co][tile] cost 1.2 ms.
      float* d_re = d_in + kr * sd + static_cast<std::int64_t>(j) * cout * tiles;
      float* d_im = d_in + (n + kr) * sd + static_cast<std::int64_t>(j) * cout * tiles;
      for (int tile = 0; tile < tiles; ++tile) {
        const float* ya = prod_a + tile * ps;
        const float* yb = prod_b + tile * ps;
        float* re = d_re + static_cast<std::int64_t>(tile) * cout;
        float* im = d_im + static_cast<std::int64_t>(tile) * cout;
        for (int co = 0; co < cout; ++co) {
          re[co] = ya[co] - yb[cout + co];
          im[co] = ya[cout + co] + yb[co];
        }
      }
    }
  });
  lap("product");
  // D, E and the scatter, per tile and group of 16 output channels, in
  // per-thread scratch that stays in L1/L2 (before, each step streamed a
  // buffer of MBs through memory): per column bin j the inverse column FFT
  // over kr of the group's lanes (D's lanes (j, tile, co): 16 in a row),
  // only the t valid rows, into planes (j, part) of lanes (r, co); the
  // inverse row DFT as one product over them (columns c < t); bias,
  // activation and the tile's t x t outputs into the output planes.
  constexpr int kGroup = 2 * kBlock;                                   // output channels per item
  const std::int64_t lanes_e = static_cast<std::int64_t>(t) * kGroup;  // (r, co)
  const int groups = (cout + kGroup - 1) / kGroup;
  // The product's output planes a whole number of pixel tiles apart: its last
  // tile may run past lanes_e.
  const std::int64_t plane_e = RoundUp(lanes_e, kt.pixel_block);
  const std::int64_t cq = static_cast<std::int64_t>(cout) * tiles;
  out = sink != nullptr ? SinkImage(*sink, cout, oh, ow)
                        : Allocate(ws, id, cout, oh, ow, ow, static_cast<std::int64_t>(oh) * ow);
  ws.fft_back.resize(threads);
  for (auto& v : ws.fft_back)
    Scratch(v, 2 * kFftBinsJ * lanes_e + d.irow_blocks * kBlock * plane_e + kSlack);
  ParallelForIndexed(threads, static_cast<std::int64_t>(tiles) * groups, 1,
                     [&](std::int64_t lo_, std::int64_t hi_, int slot) {
                       float* const spectra = ws.fft_back[slot].data();
                       float* const cols_out = spectra + 2 * kFftBinsJ * lanes_e;
                       for (std::int64_t item = lo_; item < hi_; ++item) {
                         const int tile = static_cast<int>(item / groups),
                                   co0 = static_cast<int>(item % groups) * kGroup;
                         const int ty = tile / ntx, tx = tile % ntx;
                         // Lanes past the last channel read the next tile's (or the plane's
                         // slack) and are dropped.
                         for (int j = 0; j < kFftBinsJ; ++j)
                           kt.fft32(d_in + j * cq + static_cast<std::int64_t>(tile) * cout + co0,
                                    sd, spectra + 2 * j * lanes_e, kGroup, kGroup, true, t);
                         kernels::ConvArgs e;
                         e.in = spectra, e.in_plane = lanes_e, e.in_channels = 2 * kFftBinsJ,
                         e.taps = kTap0;
                         e.num_taps = 1, e.weights = d.irow.data(), e.bias = kZeros.data();
                         e.blocks = d.irow_blocks, e.out = cols_out, e.out_plane = plane_e;
                         kt.conv(e, 0, lanes_e);
                         const int have = std::min(kGroup, cout - co0);
                         float bias[kGroup] = {};
                         for (int l = 0; l < have; ++l) bias[l] = st.packed_bias[co0 + l];
                         for (int c = 0; c < t; ++c)
                           for (int r = 0; r < t; ++r) {
                             float* v = cols_out + c * plane_e + r * kGroup;
                             for (int l = 0; l < kGroup; ++l) v[l] += bias[l];
                           }
                         if (st.epilogue != kernels::Epilogue::kNone)
                           kt.activate(st.epilogue, st.alpha, cols_out, cols_out, t * plane_e);
                         const int rows = std::min(t, oh - ty * t), cols = std::min(t, ow - tx * t);
                         for (int l = 0; l < have; ++l)
                           for (int r = 0; r < rows; ++r) {
                             float* dst = out.data + (co0 + l) * out.ps +
                                          static_cast<std::int64_t>(ty * t + r) * out.rs + tx * t;
                             const float* v = cols_out + r * kGroup + l;
                             for (int c = 0; c < cols; ++c) dst[c] = v[c * plane_e];
                           }
                       }
                     });
  lap("scatter");
}

}  // namespace stride::inference
