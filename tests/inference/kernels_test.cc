// The vector epilogues (every activation of the graph language) on every ISA
// this CPU has, against a float64 reference and the scalar float reference.

#include "kernels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "stride/inference/cost_model.h"

namespace stride::inference::kernels {
namespace {

std::vector<const KernelTable*> Tables() {
  std::vector<const KernelTable*> t{&SelectKernels("generic")};
#if defined(__x86_64__)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
    t.push_back(&SelectKernels("avx2"));
  if (__builtin_cpu_supports("avx512f")) t.push_back(&SelectKernels("avx512"));
#endif
  return t;
}

double Reference(Epilogue e, double alpha, double x) {
  switch (e) {
    case Epilogue::kNone:
      return x;
    case Epilogue::kRelu:
      return x > 0 ? x : 0;
    case Epilogue::kLeakyRelu:
      return x > 0 ? x : alpha * x;
    case Epilogue::kElu:
      return x > 0 ? x : alpha * std::expm1(x);
    case Epilogue::kSigmoid:
      return 1 / (1 + std::exp(-x));
    case Epilogue::kSoftplus:
      return x > 20 ? x : std::log1p(std::exp(x));
    case Epilogue::kTanh:
      return std::tanh(x);
  }
  return x;
}

// Inputs: a dense grid over the range where the activations bend, tiny and
// huge magnitudes, signed zeros, and an odd count so every tail path runs.
std::vector<float> Inputs() {
  std::vector<float> x;
  for (int i = -40000; i <= 40000; ++i) x.push_back(static_cast<float>(i) * 5e-4f);
  for (float m = 1e-30f; m < 1e4f; m *= 1.7f) x.insert(x.end(), {m, -m});
  x.insert(x.end(), {0.0f, -0.0f, 19.99f, 20.0f, 20.01f, 87.5f, -87.5f, 88.5f, -88.5f, 200.0f,
                     -200.0f, 3e38f, -3e38f});
  std::mt19937 rng(11);
  std::normal_distribution<float> g(0.0f, 3.0f);
  for (int i = 0; i < 10001; ++i) x.push_back(g(rng));
  return x;
}

struct Case {
  Epilogue e;
  float alpha;
  const char* name;
};
const Case kCases[] = {
    {Epilogue::kRelu, 0.0f, "relu"},       {Epilogue::kLeakyRelu, 0.1f, "leaky"},
    {Epilogue::kElu, 1.0f, "elu"},         {Epilogue::kElu, 0.7f, "elu0.7"},
    {Epilogue::kSigmoid, 0.0f, "sigmoid"}, {Epilogue::kSoftplus, 0.0f, "softplus"},
    {Epilogue::kTanh, 0.0f, "tanh"}};

TEST(KernelsTest, VectorActivationsMatchAFloat64ReferenceOnEveryIsa) {
  const std::vector<float> x = Inputs();
  for (const KernelTable* k : Tables()) {
    for (const Case& c : kCases) {
      std::vector<float> y(x.size());
      k->activate(c.e, c.alpha, x.data(), y.data(), static_cast<std::int64_t>(x.size()));
      double worst = 0.0, worst_scalar = 0.0;
      float worst_x = 0.0f;
      for (std::size_t i = 0; i < x.size(); ++i) {
        const double ref = Reference(c.e, c.alpha, x[i]);
        // Relative error, with an absolute floor far below anything a network
        // output can resolve (sigmoid(-200) is 1e-87 in double).
        const double err = std::abs(y[i] - ref) / std::max(std::abs(ref), 1e-30);
        const float s = ActivateScalar(c.e, c.alpha, x[i]);
        const double err_s = std::abs(double(s) - ref) / std::max(std::abs(ref), 1e-30);
        ASSERT_FALSE(std::isnan(y[i])) << k->name << " " << c.name << " x=" << x[i];
        if (err > worst) worst = err, worst_x = x[i];
        worst_scalar = std::max(worst_scalar, err_s);
      }
      std::cout << "[activation] " << k->name << " " << c.name << ": max relative error " << worst
                << " at x=" << worst_x << " (scalar libm: " << worst_scalar << ")\n";
      // A few float ulps (6e-8 each): far inside the 1e-4 parity with PyTorch.
      EXPECT_LT(worst, 5e-7) << k->name << " " << c.name << " at x=" << worst_x;
    }
  }
}

TEST(KernelsTest, InPlaceAndEveryLengthAgree) {
  std::vector<float> x;
  for (int i = 0; i < 100; ++i) x.push_back(0.37f * static_cast<float>(i) - 18.0f);
  for (const KernelTable* k : Tables())
    for (const Case& c : kCases)
      for (std::int64_t n = 0; n <= 37; ++n) {
        std::vector<float> out(x.size(), -7.0f), in_place(x);
        k->activate(c.e, c.alpha, x.data(), out.data(), n);
        k->activate(c.e, c.alpha, in_place.data(), in_place.data(), n);
        for (std::int64_t i = 0; i < n; ++i) ASSERT_EQ(out[i], in_place[i]);
        for (std::size_t i = n; i < x.size(); ++i) ASSERT_EQ(out[i], -7.0f) << "wrote past n";
      }
}

TEST(KernelsTest, PoolRowsMatchAScalarPoolForEveryKernelStrideAndWidth) {
  // Rows of 300 floats with slack after the last: the kernels may read up to
  // two vectors past a window.
  constexpr int kRs = 300, kRows = 5;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  std::vector<float> in(kRs * kRows + kSlack);
  for (float& v : in) v = u(rng);
  for (const KernelTable* k : Tables())
    for (bool max : {true, false})
      for (int kernel : {1, 2, 3, 5})
        for (int stride : {1, 2, 3})
          for (int ow = 1; ow <= 40; ++ow) {
            std::vector<float> out(ow + 64, 123.0f);
            PoolArgs a;
            a.in = in.data(), a.in_rs = kRs, a.out = out.data(), a.ow = ow, a.k = kernel;
            a.stride = stride, a.max = max, a.epilogue = Epilogue::kElu, a.alpha = 1.0f;
            k->pool_row(a);
            for (int x = 0; x < ow; ++x) {
              float m = max ? in[x * stride] : 0.0f;
              for (int ky = 0; ky < kernel; ++ky)
                for (int kx = 0; kx < kernel; ++kx) {
                  const float v = in[ky * kRs + x * stride + kx];
                  m = max ? std::max(m, v) : m + v;
                }
              if (!max) m *= 1.0f / static_cast<float>(kernel * kernel);
              const float want = ActivateScalar(Epilogue::kElu, 1.0f, m);
              ASSERT_NEAR(out[x], want, 1e-6f * std::max(1.0f, std::abs(want)))
                  << k->name << (max ? " max" : " avg") << " k" << kernel << " s" << stride
                  << " ow " << ow << " x " << x;
            }
            ASSERT_EQ(out[ow], 123.0f) << "wrote past the row";
          }
}

TEST(KernelsTest, AConvPooledInRegistersIsTheConvThenItsPoolToTheLastBit) {
  // conv_pool2 against conv into a buffer, then pool_row: max and average,
  // an epilogue before the pool or none, one after; odd and even widths
  // (the last pooled columns of a row are a partial vector), 1 to 9 input
  // channels, channel counts that leave a block part empty, dilation 1 and 2.
  std::mt19937 rng(21);
  std::normal_distribution<float> g(0.0f, 1.0f);
  for (const KernelTable* k : Tables())
    for (const int cin : {1, 3, 9})
      for (const int cout : {5, 16})
        for (const int dil : {1, 2})
          for (const int w : {21, 38}) {
            const int h = 11, oh = h - 2 * dil, ow = w - 2 * dil;
            const int poh = oh / 2, pow_cols = ow / 2;
            const std::int64_t ps = (h * w + kSlack + 15) / 16 * 16;
            std::vector<float> in(cin * ps + kSlack);
            for (float& v : in) v = g(rng);
            const int blocks = (cout + kBlock - 1) / kBlock;
            std::vector<float> weights(blocks * cin * 9 * kBlock, 0.0f),
                bias(blocks * kBlock, 0.0f);
            for (int co = 0; co < cout; ++co) {
              bias[co] = g(rng);
              for (int ci = 0; ci < cin; ++ci)
                for (int t = 0; t < 9; ++t)
                  weights[((co / kBlock * cin + ci) * 9 + t) * kBlock + co % kBlock] = g(rng);
            }
            std::vector<std::int64_t> taps;
            for (int y = 0; y < 3; ++y)
              for (int x = 0; x < 3; ++x) taps.push_back(y * dil * w + x * dil);
            for (const bool max : {true, false})
              for (const Epilogue before : {Epilogue::kNone, Epilogue::kTanh}) {
                ConvArgs c;
                c.in = in.data(), c.in_plane = ps, c.in_channels = cin, c.taps = taps.data();
                c.num_taps = 9, c.weights = weights.data(), c.bias = bias.data(), c.blocks = blocks;
                c.channels = cout, c.epilogue = before;
                std::vector<float> full(blocks * kBlock * ps + kSlack);
                c.out = full.data(), c.out_plane = ps;
                k->conv(c, 0, static_cast<std::int64_t>(oh - 1) * w + ow);
                const std::int64_t pps = poh * pow_cols + kSlack;
                std::vector<float> want(blocks * kBlock * pps, 7.0f), got = want;
                PoolArgs pa;
                pa.in_rs = w, pa.ow = pow_cols, pa.k = 2, pa.stride = 2, pa.max = max;
                pa.epilogue = Epilogue::kSigmoid;
                for (int co = 0; co < cout; ++co)
                  for (int y = 0; y < poh; ++y) {
                    pa.in = full.data() + co * ps + 2 * y * w;
                    pa.out = want.data() + co * pps + y * pow_cols;
                    k->pool_row(pa);
                  }
                ConvPoolArgs fused;
                fused.conv = c;
                fused.conv.out = got.data(), fused.conv.out_plane = pps;
                fused.in_rs = w, fused.out_rs = pow_cols, fused.ow = pow_cols, fused.max = max;
                fused.epilogue = Epilogue::kSigmoid;
                k->conv_pool2(fused, 0, 2);  // two ranges of rows, as threads split them
                k->conv_pool2(fused, 2, poh);
                for (int co = 0; co < cout; ++co)
                  for (std::int64_t i = 0; i < pps; ++i)
                    ASSERT_EQ(got[co * pps + i], want[co * pps + i])
                        << k->name << " cin " << cin << " cout " << cout << " dilation " << dil
                        << " width " << w << (max ? " max" : " avg") << " channel " << co << " at "
                        << i << (i >= poh * pow_cols ? " (past the output)" : "");
              }
          }
}

TEST(KernelsTest, AGatherIsTheLaneByLaneCopyWhateverTheCellsOrder) {
  // KernelTable::gather on every ISA: cells in order with a few edges each
  // (AVX-512's permuted vectors), in order but far apart, in no order, and
  // runs that end at the planes' last cell. The planes have no slack: a read
  // past src_limit of the last one leaves the buffer (ASan's stage sees it).
  std::mt19937 rng(31);
  const int channels = 5, cells = 600;
  std::vector<float> src(channels * cells);
  for (std::size_t i = 0; i < src.size(); ++i) src[i] = static_cast<float>(i) + 0.5f;
  for (const KernelTable* k : Tables())
    for (int pattern = 0; pattern < 6; ++pattern) {
      const std::int64_t n = 203;
      std::vector<std::int32_t> at(n);
      for (std::int64_t b = 0; b < n; ++b) {
        if (pattern == 0) at[b] = static_cast<std::int32_t>(b * cells / n);  // ~1.5 per cell
        if (pattern == 1) at[b] = static_cast<std::int32_t>(rng() % cells);
        if (pattern == 2) at[b] = static_cast<std::int32_t>(cells - 1 - (n - 1 - b) / 4);
        if (pattern == 3) at[b] = static_cast<std::int32_t>(rng() % cells);
        // A vector's last lane 31 cells past its first (the most a vector
        // pair holds), then 32.
        if (pattern == 4) at[b] = static_cast<std::int32_t>(2 * b + (b % 16 == 15 ? 1 : 0));
        if (pattern == 5) at[b] = static_cast<std::int32_t>(2 * b + (b % 16 == 15 ? 2 : 0));
      }
      if (pattern == 3) std::sort(at.begin(), at.end());
      const std::int64_t dst_plane = n + 13;
      std::vector<float> got(channels * dst_plane, -1.0f);
      k->gather(src.data(), cells, cells, channels, at.data(), n, got.data(), dst_plane);
      for (int c = 0; c < channels; ++c)
        for (std::int64_t b = 0; b < n; ++b)
          ASSERT_EQ(got[c * dst_plane + b], src[c * cells + at[b]])
              << k->name << " pattern " << pattern << " channel " << c << " edge " << b;
      for (int c = 0; c < channels; ++c)
        for (std::int64_t b = n; b < dst_plane; ++b)
          ASSERT_EQ(got[c * dst_plane + b], -1.0f) << k->name << ": wrote past edge n, at " << b;
    }
}

TEST(KernelsTest, AConvAccumulatingOntoItsOutputIsTheConvOverAllChannels) {
  // ConvArgs::accumulate: channels [0, a) with the bias, stored, then
  // [a, c) starting from that output, is the conv over [0, c) to the last
  // bit, on the tile path and the per-pixel path, with an epilogue at the
  // end only (the edge head's split trunk layer).
  std::mt19937 rng(29);
  std::normal_distribution<float> g(0.0f, 1.0f);
  for (const KernelTable* k : Tables())
    for (const int a_in : {1, 48, 64}) {
      const int cin = a_in + 16, cout = 21, npix = 1000;
      const std::int64_t ps = npix + kSlack;
      std::vector<float> in(cin * ps + kSlack);
      for (float& v : in) v = g(rng);
      const int blocks = (cout + kBlock - 1) / kBlock;
      std::vector<float> weights(blocks * cin * kBlock), bias(blocks * kBlock);
      for (float& v : weights) v = g(rng);
      for (float& v : bias) v = g(rng);
      // The packed weights [block][ci][kBlock] of channels [c0, c0 + n).
      auto part = [&](int c0, int n) {
        std::vector<float> w(blocks * n * kBlock);
        for (int b = 0; b < blocks; ++b)
          std::copy_n(weights.begin() + (b * cin + c0) * kBlock, n * kBlock,
                      w.begin() + b * n * kBlock);
        return w;
      };
      static const std::int64_t kTap0[1] = {0};
      ConvArgs c;
      c.in = in.data(), c.in_plane = ps, c.in_channels = cin, c.taps = kTap0, c.num_taps = 1;
      c.weights = weights.data(), c.bias = bias.data(), c.blocks = blocks, c.channels = cout;
      c.epilogue = Epilogue::kLeakyRelu, c.alpha = 0.3f;
      std::vector<float> whole(blocks * kBlock * ps + kSlack);
      c.out = whole.data(), c.out_plane = ps;
      k->conv(c, 0, npix);
      std::vector<float> split(whole.size());
      const std::vector<float> first = part(0, a_in), second = part(a_in, cin - a_in);
      c.out = split.data(), c.in_channels = a_in, c.weights = first.data();
      c.epilogue = Epilogue::kNone;
      k->conv(c, 0, npix);
      c.in = in.data() + a_in * ps, c.in_channels = cin - a_in, c.weights = second.data();
      c.epilogue = Epilogue::kLeakyRelu, c.accumulate = true;
      const std::int64_t cut = (npix - 7) / k->pixel_block * k->pixel_block;
      k->conv(c, 0, cut);
      for (std::int64_t p = cut; p < npix; p += 3)  // a few pixels: the per-pixel path
        k->conv(c, p, std::min<std::int64_t>(npix, p + 3));
      for (int co = 0; co < cout; ++co)
        for (int p = 0; p < npix; ++p)
          ASSERT_EQ(split[co * ps + p], whole[co * ps + p])
              << k->name << " " << a_in << " + " << cin - a_in << " channels, output " << co
              << " at " << p;
    }
}

TEST(KernelsTest, ACompactOutputIsTheWideOneWithoutItsUnusedColumns) {
  // ConvArgs::out_w on every ISA (masked stores where compact_out is set,
  // lane by lane elsewhere): the same bits as the wide output's first out_w
  // columns, nothing past the last tile, for pixel ranges split as threads
  // split them (a last range of a few pixels takes the per-pixel path);
  // with ConvArgs::out_end, nothing past a plane's last pixel.
  std::mt19937 rng(23);
  std::normal_distribution<float> g(0.0f, 1.0f);
  for (const KernelTable* k : Tables())
    for (const int w : {16, 37, 64, 99})
      for (const int dil : {1, 4}) {
        const int cin = 3, cout = 11, h = 12, oh = h - 2 * dil, ow = w - 2 * dil;
        if (ow < kCompactMinWidth) continue;
        const std::int64_t ps = (h * w + kSlack + 15) / 16 * 16;
        std::vector<float> in(cin * ps + kSlack);
        for (float& v : in) v = g(rng);
        const int blocks = (cout + kBlock - 1) / kBlock;
        std::vector<float> weights(blocks * cin * 9 * kBlock), bias(blocks * kBlock);
        for (float& v : weights) v = g(rng);
        for (float& v : bias) v = g(rng);
        std::vector<std::int64_t> taps;
        for (int y = 0; y < 3; ++y)
          for (int x = 0; x < 3; ++x) taps.push_back(y * dil * w + x * dil);
        ConvArgs c;
        c.in = in.data(), c.in_plane = ps, c.in_channels = cin, c.taps = taps.data();
        c.num_taps = 9, c.weights = weights.data(), c.bias = bias.data(), c.blocks = blocks;
        c.channels = cout, c.epilogue = Epilogue::kElu, c.alpha = 1.0f;
        const std::int64_t npix = static_cast<std::int64_t>(oh - 1) * w + ow;
        std::vector<float> wide(blocks * kBlock * ps + kSlack);
        c.out = wide.data(), c.out_plane = ps;
        k->conv(c, 0, npix);
        const std::int64_t cps = oh * ow + kSlack;
        std::vector<float> compact(blocks * kBlock * cps, 5.0f);
        c.out = compact.data(), c.out_plane = cps, c.in_rs = w, c.out_w = ow;
        const std::int64_t cut = (npix - 7) / k->pixel_block * k->pixel_block;
        k->conv(c, 0, cut / 2 / k->pixel_block * k->pixel_block);
        k->conv(c, cut / 2 / k->pixel_block * k->pixel_block, cut);
        k->conv(c, cut, npix);  // fewer pixels than a tile
        // Planes without slack (ConvArgs::out_end): not a lane past each.
        const std::int64_t tight_ps = static_cast<std::int64_t>(oh) * ow;
        std::vector<float> tight(blocks * kBlock * tight_ps + kSlack, 5.0f);
        c.out = tight.data(), c.out_plane = tight_ps, c.out_end = tight_ps;
        k->conv(c, 0, cut);
        k->conv(c, cut, npix);
        for (std::int64_t i = 0; i < blocks * kBlock * tight_ps; ++i)
          ASSERT_EQ(tight[i], compact[i / tight_ps * cps + i % tight_ps])
              << k->name << " width " << w << " dilation " << dil << ": plane " << i / tight_ps
              << " without slack differs at " << i % tight_ps;
        for (std::int64_t i = blocks * kBlock * tight_ps;
             i < static_cast<std::int64_t>(tight.size()); ++i)
          ASSERT_EQ(tight[i], 5.0f) << k->name << ": wrote past the last plane's end, at " << i;
        for (int co = 0; co < cout; ++co) {
          for (int y = 0; y < oh; ++y)
            for (int x = 0; x < ow; ++x)
              ASSERT_EQ(compact[co * cps + y * ow + x], wide[co * ps + y * w + x])
                  << k->name << " width " << w << " dilation " << dil << " channel " << co
                  << " at (" << y << ", " << x << ")";
          // The last tile may run a tile past the last pixel, into the slack.
          for (std::int64_t i = oh * ow + k->pixel_block; i < cps; ++i)
            ASSERT_EQ(compact[co * cps + i], 5.0f)
                << k->name << " width " << w << ": wrote past the last tile, at " << i;
        }
      }
}

// The FFT kernels' tests: kN lanes (a partial last vector) of `planes`
// random planes, kPlane floats apart (slack included).
constexpr int kN = 37;
constexpr std::int64_t kPlane = kN + kSlack;
std::vector<float> FftInput(int planes, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> in(planes * kPlane);
  for (float& v : in) v = g(rng);
  return in;
}

TEST(KernelsTest, Fft32IsTheDftInFloat64ToAFewUlps) {
  // Forward and inverse, all 32 outputs and the first 18 (the FFT
  // convolution's inverse column DFT), a lane count that ends in a partial
  // vector; against the DFT summed in double.
  const std::vector<float> in = FftInput(64, 29);
  for (const KernelTable* k : Tables())
    for (const bool inverse : {false, true})
      for (const int rows : {32, 18}) {
        std::vector<float> out(2 * rows * kPlane + kSlack, 9.0f);
        k->fft32(in.data(), kPlane, out.data(), kPlane, kN, inverse, rows);
        double worst = 0.0;
        for (int p = 0; p < kN; ++p) {
          double scale = 0.0;
          for (int r = 0; r < 64; ++r) scale += std::abs(in[r * kPlane + p]);
          for (int kk = 0; kk < rows; ++kk) {
            double re = 0.0, im = 0.0;
            for (int r = 0; r < 32; ++r) {
              const double a = (inverse ? 1 : -1) * 6.283185307179586 * kk * r / 32;
              const double xr = in[r * kPlane + p], xi = in[(32 + r) * kPlane + p];
              re += xr * std::cos(a) - xi * std::sin(a);
              im += xr * std::sin(a) + xi * std::cos(a);
            }
            worst = std::max({worst, std::abs(out[kk * kPlane + p] - re) / scale,
                              std::abs(out[(rows + kk) * kPlane + p] - im) / scale});
          }
        }
        std::cout << "[fft32] " << k->name << (inverse ? " inverse" : " forward") << ", " << rows
                  << " rows: max error " << worst << " of the sum of |inputs|\n";
        EXPECT_LT(worst, 2e-7) << k->name;
      }
}

TEST(KernelsTest, Rfft32IsTheRealDftInFloat64ToAFewUlps) {
  const std::vector<float> in = FftInput(32, 31);
  for (const KernelTable* k : Tables()) {
    std::vector<float> out(34 * kPlane + kSlack, 9.0f);
    k->rfft32(in.data(), kPlane, out.data(), kPlane, kN);
    double worst = 0.0;
    for (int p = 0; p < kN; ++p) {
      double scale = 0.0;
      for (int c = 0; c < 32; ++c) scale += std::abs(in[c * kPlane + p]);
      for (int j = 0; j <= 16; ++j) {
        double re = 0.0, im = 0.0;
        for (int c = 0; c < 32; ++c) {
          const double a = -6.283185307179586 * j * c / 32;
          re += in[c * kPlane + p] * std::cos(a);
          im += in[c * kPlane + p] * std::sin(a);
        }
        worst = std::max({worst, std::abs(out[2 * j * kPlane + p] - re) / scale,
                          std::abs(out[(2 * j + 1) * kPlane + p] - im) / scale});
      }
    }
    std::cout << "[rfft32] " << k->name << ": max error " << worst << " of the sum of |inputs|\n";
    EXPECT_LT(worst, 2e-7) << k->name;
  }
}

TEST(KernelsTest, BatchedMotionFeaturesAreTheScalarOnesToTheLastBit) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> pos(-20.0f, 20.0f), yaw(-3.2f, 3.2f),
      wound(-700.0f, 700.0f);
  std::vector<float> edges;
  for (int i = 0; i < 3000; ++i) {
    const float x = pos(rng), y = pos(rng);
    const float gx = i % 7 == 0 ? x : x + 0.1f * pos(rng),
                gy = i % 11 == 0 ? y : y + 0.1f * pos(rng);
    const float a = i % 5 == 0 ? wound(rng) : yaw(rng), b = i % 13 == 0 ? wound(rng) : yaw(rng);
    edges.insert(edges.end(), {x, y, a, gx, gy, b});
  }
  // Exact angles and far-wound yaws (libm's path).
  edges.insert(edges.end(), {0, 0, 3.14159265f, 1, 0, -3.14159265f, 0, 0, 0, -1, 0,  0,
                             1, 1, 2e5f,        1, 1, -3e6f,        0, 0, 0, 0,  -1, 1.5707964f});
  const std::int64_t n = static_cast<std::int64_t>(edges.size() / 6);
  for (const KernelTable* k : Tables()) {
    std::vector<float> out(10 * (n + 8));
    k->motion_features(edges.data(), n, out.data(), n + 8);
    int off_by_one = 0;
    for (std::int64_t b = 0; b < n; ++b) {
      double f[10];
      MotionFeatures(edges.data() + 6 * b, f);
      for (int c = 0; c < 10; ++c) {
        const float want = static_cast<float>(f[c]), got = out[c * (n + 8) + b];
        if (got == want) continue;
        // A double result within ~1e-15 of libm's may round to the next float.
        ASSERT_TRUE(got == std::nextafter(want, got) && std::nextafter(want, got) != want)
            << k->name << " edge " << b << " feature " << c << ": " << got << " vs " << want;
        ++off_by_one;
      }
    }
    std::cout << "[motion] " << k->name << ": " << off_by_one << " of " << 10 * n
              << " features one float ulp from libm's\n";
    EXPECT_LT(off_by_one, n / 100 + 2);
  }
}

}  // namespace
}  // namespace stride::inference::kernels
