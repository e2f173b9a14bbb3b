#include "executor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "fft_conv.h"
#include "stride/core/error.h"
#include "thread_pool.h"

namespace stride::inference {

using arch::Op;
using kernels::kBlock;
using kernels::kSlack;

Image Allocate(Workspace::Impl& ws, int id, int c, int h, int w, std::int64_t rs,
               std::int64_t npix) {
  Image im;
  im.c = c, im.h = h, im.w = w, im.rs = rs;
  im.ps = RoundUp(npix + kSlack, 16);
  im.data = ws.Buffer(id, RoundUp(c, kBlock) * im.ps + kSlack);
  return im;
}

Image SinkImage(std::vector<float>& sink, int c, int h, int w) {
  sink.resize(static_cast<std::size_t>(c) * h * w);
  Image im;
  im.c = c, im.h = h, im.w = w, im.rs = w, im.ps = static_cast<std::int64_t>(h) * w;
  im.data = sink.data();
  return im;
}

namespace {

// Pixels [p0, p1) of every channel pair of `img` into `pairs` (planes of
// img.ps words, as Bf16Pairs lays them out).
void PackRange(const Image& img, std::int64_t p0, std::int64_t p1, std::uint32_t* pairs,
               const kernels::KernelTable& k) {
  for (int c = 0; c < img.c; c += 2) {
    const float* lo = img.data + c * img.ps;
    const float* hi = c + 1 < img.c ? lo + img.ps : nullptr;
    k.pack_bf16_pairs(lo + p0, hi != nullptr ? hi + p0 : nullptr, p1 - p0,
                      pairs + (c / 2) * img.ps + p0);
  }
}

// The input of a bf16 conv as channel pairs, every plane whole (slack
// included: the taps and the last vector block read past the pixels).
const std::uint32_t* Bf16Pairs(const Step& st, const Image& src, Workspace::Impl& ws,
                               const kernels::KernelTable& k, int threads) {
  STRIDE_CHECK(src.c == st.cin);
  const std::int64_t words = static_cast<std::int64_t>((st.cin + 1) / 2) * src.ps + kSlack;
  if (static_cast<std::int64_t>(ws.pairs.size()) < words) ws.pairs.assign(words, 0u);
  std::uint32_t* const out = ws.pairs.data();
  // Pieces of pixels, as the producing layer split them: each thread packs
  // pixels it wrote, from its own cache.
  constexpr std::int64_t kPiece = 2048;
  ParallelFor(threads, src.ps, kPiece,
              [&](std::int64_t p0, std::int64_t p1) { PackRange(src, p0, p1, out, k); });
  return out;
}

// Every `step`-th of `n` elements from `src` to `dst` (a row of a repack).
template <typename T>
void CopyRow(const T* src, int step, int n, T* dst) {
  if (step == 1) {
    std::memcpy(dst, src, sizeof(T) * n);
  } else {
    for (int x = 0; x < n; ++x) dst[x] = src[static_cast<std::int64_t>(x) * step];
  }
}

// Loads one byte of every cache line that a conv over output pixels
// [b, e) reads from `planes` input planes (`plane` words of 4 bytes apart;
// pixel p reads words [p + taps.front(), p + taps.back() + pixel_block)).
// On two or more threads, part of a range's input was written by another
// core: the rows across the split from the previous layer, and the halo.
// The conv tile reads 3 vectors from each of 32 planes in turn, so those
// misses come one after another and the hardware prefetchers lose them;
// these independent loads overlap them. stride_net, 200 x 200, 2 threads of
// an AMD EPYC: 1.74 -> 1.66 ms (fp32), 1.00 -> 0.95 ms (bf16); the tasks
// next to the split had run 30-50% slower than the others, at the same
// speed as the rest on one thread. There the input is this core's own and
// the loads cost 2%, so it skips them.
void LoadAhead(const void* data, std::int64_t plane, int planes, std::int64_t b, std::int64_t e,
               const std::vector<std::int64_t>& taps, int pixel_block) {
  constexpr std::int64_t kLine = 64;
  const std::int64_t from = std::max<std::int64_t>(0, (b + taps.front()) * 4) & ~(kLine - 1);
  const std::int64_t to = std::min(plane, e + taps.back() + pixel_block) * 4;
  const auto* bytes = static_cast<const unsigned char*>(data);
  unsigned sum = 0;
  for (int c = 0; c < planes; ++c, bytes += plane * 4)
    for (std::int64_t q = from; q < to; q += kLine) sum += bytes[q];
  asm volatile("" : : "r"(sum));  // keeps the loads
}

// `buffer` sized for the pairs of `img`, or null without one.
std::uint32_t* PairsFor(const Image& img, std::vector<std::uint32_t>* buffer) {
  if (buffer == nullptr) return nullptr;
  const std::int64_t words = static_cast<std::int64_t>((img.c + 1) / 2) * img.ps + kSlack;
  if (static_cast<std::int64_t>(buffer->size()) < words) buffer->assign(words, 0u);
  return buffer->data();
}

// The operands of conv step `st` on `src` from its flat index `first` on:
// bf16 pairs when `pairs` is set (Bf16Pairs), else fp32.
kernels::ConvArgs ConvOperands(const Step& st, const Image& src, const std::uint32_t* pairs,
                               std::int64_t first, const std::vector<std::int64_t>& taps) {
  kernels::ConvArgs a;
  a.in = src.data + first, a.in_plane = src.ps, a.in_channels = st.cin;
  a.taps = taps.data(), a.num_taps = static_cast<int>(taps.size());
  a.weights = st.packed.data(), a.bias = st.packed_bias.data(), a.blocks = st.blocks;
  a.channels = st.cout;
  a.epilogue = st.epilogue, a.alpha = st.alpha;
  a.accumulate = st.accumulate;
  if (pairs != nullptr) a.in_pairs = pairs + first, a.weight_pairs = st.packed_bf16.data();
  return a;
}

// A conv with its pool fused (Step::pooled): bands of kBandRows pooled rows,
// each computed as conv rows into this thread's band buffer (a few hundred
// KB, so it stays in L2) and pooled from there. Every conv output is the
// same sum as in the unfused conv, so the results are the same bits.
void RunConvPooled(const Step& st, const Image& src, const std::uint32_t* pairs, int oh, int ow,
                   Image& out, Workspace::Impl& ws, int id, const kernels::KernelTable& k,
                   int threads, std::vector<std::uint32_t>* emit_buffer) {
  constexpr int kBandRows = 8;
  const int pk = st.pool_k, s = st.pool_s;
  const int poh = (oh - pk) / s + 1, pow_cols = (ow - pk) / s + 1;
  out =
      Allocate(ws, id, st.cout, poh, pow_cols, pow_cols, static_cast<std::int64_t>(poh) * pow_cols);
  std::uint32_t* const emit = PairsFor(out, emit_buffer);
  if (pairs == nullptr && pk == 2 && s == 2) {
    // 2 x 2, stride 2 (stride_net's pool): pooled in registers, rows spread
    // over the threads.
    kernels::ConvPoolArgs pa;
    pa.conv = ConvOperands(st, src, nullptr, 0, ws.taps);
    pa.conv.out = out.data, pa.conv.out_plane = out.ps;
    pa.in_rs = src.rs, pa.out_rs = out.rs, pa.ow = pow_cols, pa.max = st.pool_max;
    pa.epilogue = st.pool_epilogue, pa.alpha = st.pool_alpha;
    ParallelFor(threads, poh, 1, [&](std::int64_t y0, std::int64_t y1) {
      if (threads > 1)  // conv rows [2 y0, 2 y1)
        LoadAhead(src.data, src.ps, st.cin, 2 * y0 * src.rs, (2 * y1 - 1) * src.rs + ow, ws.taps,
                  k.pixel_block);
      k.conv_pool2(pa, static_cast<int>(y0), static_cast<int>(y1));
      if (emit != nullptr) PackRange(out, y0 * out.rs, y1 * out.rs, emit, k);
    });
    return;
  }
  const int bands = (poh + kBandRows - 1) / kBandRows;
  const std::int64_t band_npix =
      static_cast<std::int64_t>((kBandRows - 1) * s + pk - 1) * src.rs + ow;
  const std::int64_t bps = RoundUp(band_npix + kSlack, 16);
  const std::int64_t band_floats = RoundUp(st.cout, kBlock) * bps + kSlack;
  const int t = std::max(1, std::min(threads, bands));
  if (static_cast<int>(ws.bands.size()) < t) ws.bands.resize(t);
  for (int i = 0; i < t; ++i)
    if (static_cast<std::int64_t>(ws.bands[i].size()) < band_floats)
      ws.bands[i].assign(band_floats, 0.0f);
  ParallelForIndexed(t, bands, 1, [&](std::int64_t b0, std::int64_t b1, int slot) {
    float* band = ws.bands[slot].data();
    kernels::PoolArgs pa;
    pa.in_rs = src.rs, pa.ow = pow_cols, pa.k = pk, pa.stride = s, pa.max = st.pool_max;
    pa.epilogue = st.pool_epilogue, pa.alpha = st.pool_alpha;
    for (std::int64_t b = b0; b < b1; ++b) {
      const int y0 = static_cast<int>(b) * kBandRows, y1 = std::min(poh, y0 + kBandRows);
      const int r0 = y0 * s, r1 = (y1 - 1) * s + pk;  // conv rows [r0, r1)
      kernels::ConvArgs a =
          ConvOperands(st, src, pairs, static_cast<std::int64_t>(r0) * src.rs, ws.taps);
      a.out = band, a.out_plane = bps;
      (pairs != nullptr ? k.conv_bf16 : k.conv)(
          a, 0, static_cast<std::int64_t>(r1 - r0 - 1) * src.rs + ow);
      for (int c = 0; c < st.cout; ++c)
        for (int y = y0; y < y1; ++y) {
          pa.in = band + c * bps + static_cast<std::int64_t>(y * s - r0) * src.rs;
          pa.out = out.data + c * out.ps + static_cast<std::int64_t>(y) * out.rs;
          k.pool_row(pa);
        }
      if (emit != nullptr) PackRange(out, y0 * out.rs, y1 * out.rs, emit, k);
    }
  });
}

// `given`: the input as bf16 pairs, emitted by the step before (else they
// are made here when `bf16`); `emit`: where to write the output's pairs for
// the next step, when it wants them (RunSection), else null; `pairs_only`:
// only that step reads the output, so a bf16 conv need not store it in fp32.
// `sink`: the output goes there, compact and without slack (Workspace::
// Impl::sink), if its rows are wide enough; returns whether it did.
bool RunConv(const Step& st, const Image& src_in, Image& out, Workspace::Impl& ws, int id,
             const kernels::KernelTable& k, int threads, bool bf16, const std::uint32_t* given,
             std::vector<std::uint32_t>* emit_buffer, bool pairs_only,
             std::vector<float>* sink = nullptr) {
  Image src = src_in;
  if (st.ph > 0 || st.pw > 0) {  // zero padding: a padded copy
    const int h = src.h + 2 * st.ph, w = src.w + 2 * st.pw;
    if (static_cast<std::int64_t>(ws.scratch.size()) <
        st.cin * RoundUp(h * w + kSlack, 16) + kSlack)
      ws.scratch.assign(st.cin * RoundUp(h * w + kSlack, 16) + kSlack, 0.0f);
    Image p;
    p.c = st.cin, p.h = h, p.w = w, p.rs = w, p.ps = RoundUp(h * w + kSlack, 16);
    p.data = ws.scratch.data();
    std::fill(ws.scratch.begin(), ws.scratch.end(), 0.0f);
    for (int c = 0; c < st.cin; ++c)
      for (int y = 0; y < src.h; ++y)
        std::memcpy(p.data + c * p.ps + (y + st.ph) * p.rs + st.pw,
                    src.data + c * src.ps + y * src.rs, sizeof(float) * src.w);
    src = p;
  }
  const int oh = src.h - (st.kh - 1) * st.dh, ow = src.w - (st.kw - 1) * st.dw;
  ws.taps.clear();
  for (int y = 0; y < st.kh; ++y)
    for (int x = 0; x < st.kw; ++x) ws.taps.push_back(y * st.dh * src.rs + x * st.dw);
  const std::int64_t npix = (oh - 1) * src.rs + ow;
  const std::uint32_t* pairs = !bf16              ? nullptr
                               : given != nullptr ? given
                                                  : Bf16Pairs(st, src, ws, k, threads);
  if (st.pooled) {
    RunConvPooled(st, src, pairs, oh, ow, out, ws, id, k, threads, emit_buffer);
    return false;
  }
  // An output the wide layout would waste columns of is written compact by
  // kernels that store parts of vectors (ConvArgs::out_w), else written wide
  // and repacked.
  const bool compactable = k.compact_out && st.sh == 1 && st.sw == 1 &&
                           src.rs >= kernels::kCompactMinWidth && ow >= kernels::kCompactMinWidth;
  if (!compactable) sink = nullptr;
  STRIDE_CHECK(sink == nullptr || (emit_buffer == nullptr && st.cout % kBlock == 0));
  const bool narrow = RepacksOutput(st, src.rs, ow);
  const bool compact = compactable && (narrow || sink != nullptr);
  const bool repack = narrow && !compact;
  STRIDE_CHECK(!st.accumulate || (pairs == nullptr && !compact && !repack && sink == nullptr));
  // A bf16 conv writes the output's pairs from its registers (ConvArgs::
  // out_pairs); an fp32 one's are packed from each range it wrote, still in
  // its cache. Either way no second pass over the layer.
  const bool tile_pairs = pairs != nullptr && emit_buffer != nullptr;
  const bool fp32_out = !(tile_pairs && pairs_only);
  Image full;
  if (repack) {
    full.c = st.cout, full.h = oh, full.w = ow, full.rs = src.rs,
    full.ps = RoundUp(npix + kSlack, 16);
    const std::int64_t need = RoundUp(st.cout, kBlock) * full.ps + kSlack;
    if (fp32_out && static_cast<std::int64_t>(ws.scratch2.size()) < need)
      ws.scratch2.assign(need, 0.0f);
    full.data = fp32_out ? ws.scratch2.data() : nullptr;
  } else if (sink != nullptr) {
    out = SinkImage(*sink, st.cout, oh, ow);
    full = out;
  } else if (compact) {
    out = Allocate(ws, id, st.cout, oh, ow, ow, static_cast<std::int64_t>(oh) * ow);
    full = out;
  } else {
    out = Allocate(ws, id, st.cout, oh, ow, src.rs, npix);
    full = out;
  }
  std::uint32_t* const emit = !repack      ? PairsFor(out, emit_buffer)
                              : tile_pairs ? PairsFor(full, &ws.wide_pairs)
                                           : nullptr;
  kernels::ConvArgs a = ConvOperands(st, src, pairs, 0, ws.taps);
  a.out = fp32_out ? full.data : nullptr, a.out_plane = full.ps;
  a.out_pairs = tile_pairs ? emit : nullptr;
  if (compact) a.in_rs = src.rs, a.out_w = ow;
  if (sink != nullptr) a.out_end = out.ps;
  // Wide pixel q in the output's layout.
  auto stored = [&](std::int64_t q) {
    return compact ? q / src.rs * ow + std::min<std::int64_t>(q % src.rs, ow) : q;
  };
  const auto conv = pairs != nullptr ? k.conv_bf16 : k.conv;
  ParallelFor(threads, npix, k.pixel_block, [&](std::int64_t b, std::int64_t e) {
    if (threads > 1) {
      if (pairs != nullptr)
        LoadAhead(pairs, src.ps, (st.cin + 1) / 2, b, e, ws.taps, k.pixel_block);
      else
        LoadAhead(src.data, src.ps, st.cin, b, e, ws.taps, k.pixel_block);
    }
    conv(a, b, e);
    if (emit != nullptr && !tile_pairs) PackRange(out, stored(b), stored(e), emit, k);
  });
  if (repack) {
    const int sh = (oh - 1) / st.sh + 1, sw = (ow - 1) / st.sw + 1;
    out = Allocate(ws, id, st.cout, sh, sw, sw, static_cast<std::int64_t>(sh) * sw);
    std::uint32_t* const packed = PairsFor(out, emit_buffer);
    // By rows, as the conv split its pixels: a thread copies (and packs)
    // rows it computed.
    ParallelFor(threads, sh, 1, [&](std::int64_t y0, std::int64_t y1) {
      if (fp32_out)
        for (int c = 0; c < st.cout; ++c)
          for (auto y = static_cast<int>(y0); y < y1; ++y)
            CopyRow(full.data + c * full.ps + y * st.sh * full.rs, st.sw, sw,
                    out.data + c * out.ps + y * out.rs);
      if (packed == nullptr) return;
      if (!tile_pairs) {
        PackRange(out, y0 * out.rs, y1 * out.rs, packed, k);
        return;
      }
      for (int c = 0; c < (st.cout + 1) / 2; ++c)
        for (auto y = static_cast<int>(y0); y < y1; ++y)
          CopyRow(emit + c * full.ps + y * st.sh * full.rs, st.sw, sw,
                  packed + c * out.ps + y * out.rs);
    });
  }
  return sink != nullptr;
}

// Whether step `next` can take its input as pairs emitted by the step that
// writes it: a direct bf16 conv without padding (a padded copy, or the FFT
// path, packs its own).
bool TakesPairs(const Step& next, bool bf16) {
  return bf16 && next.kind == Kind::kConv && next.bf16 && !next.fft && next.ph == 0 && next.pw == 0;
}

void RunPool(const Step& st, const Image& in, Image& out, Workspace::Impl& ws, int id,
             const kernels::KernelTable& k, int threads) {
  const int oh = (in.h - st.kh) / st.sh + 1, ow = (in.w - st.kw) / st.sw + 1;
  out = Allocate(ws, id, in.c, oh, ow, ow, static_cast<std::int64_t>(oh) * ow);
  ParallelFor(threads, static_cast<std::int64_t>(in.c) * oh, 1,
              [&](std::int64_t b, std::int64_t e) {
                kernels::PoolArgs a;
                a.in_rs = in.rs, a.ow = ow, a.k = st.kh, a.stride = st.sh, a.max = st.max_pool;
                a.epilogue = st.epilogue, a.alpha = st.alpha;
                for (std::int64_t i = b; i < e; ++i) {
                  const std::int64_t c = i / oh, y = i % oh;
                  a.in = in.data + c * in.ps + y * st.sh * in.rs;
                  a.out = out.data + c * out.ps + y * out.rs;
                  k.pool_row(a);
                }
              });
}

// fn(c, p0, p1) over pixels [p0, p1) of channels c in [0, channels), in
// pieces of about kPiece pixels spread over the threads.
template <typename Fn>
void ParallelPlanes(int threads, int channels, std::int64_t npix, const Fn& fn) {
  constexpr std::int64_t kPiece = 8192;
  const std::int64_t per = std::max<std::int64_t>(1, (npix + kPiece - 1) / kPiece);
  const std::int64_t step = RoundUp((npix + per - 1) / per, 16);
  ParallelFor(threads, channels * per, 1, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t i = b; i < e; ++i) {
      const std::int64_t p0 = (i % per) * step;
      fn(static_cast<int>(i / per), p0, std::min(npix, p0 + step));
    }
  });
}

}  // namespace

// Runs one section on prepared input images.
void RunSection(const Section& s, Workspace::Impl& ws, const kernels::KernelTable& k, int threads,
                const float* edges, std::int64_t num_edges, int edges_value, bool bf16) {
  static const bool profile = std::getenv("STRIDE_INFERENCE_PROFILE") != nullptr;
  // Pairs a conv emitted for the next step (two buffers: a conv reads the
  // ones given to it while it writes the next).
  const std::uint32_t* given = nullptr;
  int given_value = -1;
  for (std::size_t i = 0; i < s.steps.size(); ++i) {
    const Step& st = s.steps[i];
    const auto started =
        profile ? std::chrono::steady_clock::now() : std::chrono::steady_clock::time_point{};
    struct Report {  // per-step wall time on stderr when STRIDE_INFERENCE_PROFILE is set
      const Step& st;
      bool on;
      std::chrono::steady_clock::time_point t0;
      ~Report() {
        if (on)
          std::fprintf(
              stderr, "[profile] %-12s %8.3f ms\n", st.name.c_str(),
              1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      }
    } report{st, profile, started};
    const Image& in = ws.images[st.in[0]];
    Image& out = ws.images[st.out];
    switch (st.kind) {
      case Kind::kConv:
        if (st.fft) {
          const bool sink = ws.sink != nullptr && st.out == ws.sink_value && st.readers == 1;
          RunFftConv(st, in, out, ws, st.out, k, threads, bf16 && st.bf16,
                     sink ? ws.sink : nullptr);
          ws.sink_written = ws.sink_written || sink;
        } else {
          const bool emits = i + 1 < s.steps.size() && TakesPairs(s.steps[i + 1], bf16) &&
                             s.steps[i + 1].in[0] == st.out;
          std::vector<std::uint32_t>* emit = emits ? &ws.emitted[i % 2] : nullptr;
          // The section's output, read by nothing else, straight into the
          // sink (a whole last block: no padding channels to store).
          const bool sink = ws.sink != nullptr && st.out == ws.sink_value && st.readers == 1 &&
                            !st.pooled && !emits && st.cout % kBlock == 0;
          if (RunConv(st, in, out, ws, st.out, k, threads, bf16 && st.bf16,
                      given_value == st.in[0] ? given : nullptr, emit, emits && st.readers == 1,
                      sink ? ws.sink : nullptr))
            ws.sink_written = true;
          given = emits ? emit->data() : nullptr;
          given_value = emits ? st.out : -1;
        }
        break;
      case Kind::kPool:
        RunPool(st, in, out, ws, st.out, k, threads);
        break;
      case Kind::kAffine:
      case Kind::kActivation: {
        const std::int64_t npix = (in.h - 1) * in.rs + in.w;
        out = Allocate(ws, st.out, in.c, in.h, in.w, in.rs, npix);
        ParallelPlanes(threads, in.c, npix, [&](int c, std::int64_t p0, std::int64_t p1) {
          const float* src = in.data + c * in.ps;
          float* dst = out.data + c * out.ps;
          if (st.kind == Kind::kAffine) {
            const float scale = st.scale[c], shift = st.shift[c];
            for (std::int64_t p = p0; p < p1; ++p) dst[p] = src[p] * scale + shift;
          } else {
            k.activate(st.activation, st.alpha, src + p0, dst + p0, p1 - p0);
          }
        });
        break;
      }
      case Kind::kConcat: {
        int total = 0;
        for (int v : st.in) {
          total += ws.images[v].c;
          if (ws.images[v].h != in.h || ws.images[v].w != in.w)
            STRIDE_THROW_INPUT("concat '" << st.name << "': inputs have different sizes");
        }
        out = Allocate(ws, st.out, total, in.h, in.w, in.w, static_cast<std::int64_t>(in.h) * in.w);
        // Output channel c0 comes from channel c of input part v.
        ParallelFor(threads, total, 1, [&](std::int64_t c_begin, std::int64_t c_end) {
          std::int64_t first = 0;
          for (int v : st.in) {
            const Image& part = ws.images[v];
            for (int c = 0; c < part.c; ++c) {
              const std::int64_t c0 = first + c;
              if (c0 < c_begin || c0 >= c_end) continue;
              for (int y = 0; y < part.h; ++y)
                std::memcpy(out.data + c0 * out.ps + y * out.rs,
                            part.data + c * part.ps + y * part.rs, sizeof(float) * part.w);
            }
            first += part.c;
          }
        });
        break;
      }
      case Kind::kMotion: {
        (void)edges_value;
        out = Allocate(ws, st.out, 10, 1, static_cast<int>(num_edges), num_edges, num_edges);
        k.motion_features(edges, num_edges, out.data, out.ps);
        break;
      }
    }
  }
}

}  // namespace stride::inference
