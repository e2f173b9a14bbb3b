// Body of the compute kernels; included by one translation unit per
// instruction set with STRIDE_KERNEL_NS, STRIDE_VECTOR_BYTES, STRIDE_NC and
// STRIDE_NP defined. GCC/Clang vector extensions compile to the widest vectors
// the unit's flags allow (SSE2/NEON, AVX2, AVX-512), so there is one body.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>
#if defined(__x86_64__) && (defined(__FMA__) || defined(__AVX512F__))
#include <immintrin.h>
#endif
#include <cstdint>

#include "kernels.h"
#include "stride/inference/cost_model.h"

namespace stride::inference::kernels::STRIDE_KERNEL_NS {
namespace {

// Alignment 4 makes every load and store an unaligned one; may_alias lets a
// Vec read floats.
typedef float Vec __attribute__((vector_size(STRIDE_VECTOR_BYTES), aligned(4), may_alias));
constexpr int kLanes = STRIDE_VECTOR_BYTES / 4;

// Arrays of Vec that are passed by pointer or reference are declared with
// this alignment: Clang (14) accesses them with the vector's natural
// alignment, not the typedef's 4, and an aligned move on a 4-aligned stack
// slot faults (seen under ASan, whose stack layout honours the 4).
inline constexpr std::size_t kVecAlign = STRIDE_VECTOR_BYTES;

inline Vec Load(const float* p) { return *reinterpret_cast<const Vec*>(p); }
inline void Store(float* p, Vec v) { *reinterpret_cast<Vec*>(p) = v; }
// x - 0 is x for every x (-0 and NaN included), so this folds to a broadcast.
inline Vec Splat(float x) { return x - Vec{}; }

// ---- Multiply-add ---------------------------------------------------------
//
// The engine is compiled with -ffp-contract=off (inference/CMakeLists.txt):
// no compiler fuses a * b + c on its own. Whether one does depends on the
// compiler, its optimisation level and how it laid out a loop (Clang fuses
// only within a basic block, and -O1 or sanitizer checks split them), so two
// paths written alike, ConvTile and ConvPixel, could round differently.
// Where a fused multiply-add is meant it is written MulAdd(a, b, c) = a * b + c:
// one FMA instruction, one rounding, in units that have FMA (AVX2, AVX-512,
// ARM64), and a multiply then an add, two roundings, in those that do not
// (x86-64 baseline SSE2). Either way every path of a unit gets the same bits
// from every compiler.
template <typename V>
__attribute__((always_inline)) inline V MulAdd(V a, V b, V c) {
  using Lane = std::remove_cv_t<std::remove_reference_t<decltype(a[0])>>;
  static_assert(std::is_same_v<Lane, float> || std::is_same_v<Lane, double>);
  constexpr bool kFloat = std::is_same_v<Lane, float>;
#if defined(__x86_64__) && defined(__AVX512F__)
  if constexpr (sizeof(V) == 64) {
    if constexpr (kFloat) {
      return (V)_mm512_fmadd_ps((__m512)a, (__m512)b, (__m512)c);
    } else {
      return (V)_mm512_fmadd_pd((__m512d)a, (__m512d)b, (__m512d)c);
    }
  }
#endif
#if defined(__x86_64__) && defined(__FMA__)
  if constexpr (sizeof(V) == 32) {
    if constexpr (kFloat) {
      return (V)_mm256_fmadd_ps((__m256)a, (__m256)b, (__m256)c);
    } else {
      return (V)_mm256_fmadd_pd((__m256d)a, (__m256d)b, (__m256d)c);
    }
  }
  if constexpr (sizeof(V) == 16) {
    if constexpr (kFloat) {
      return (V)_mm_fmadd_ps((__m128)a, (__m128)b, (__m128)c);
    } else {
      return (V)_mm_fmadd_pd((__m128d)a, (__m128d)b, (__m128d)c);
    }
  }
#endif
#if defined(__aarch64__) && defined(__ARM_FEATURE_FMA)
  // Per lane; each lane is one fmla, and the loop vectorises.
  V r;
  for (int i = 0; i < static_cast<int>(sizeof(V) / sizeof(Lane)); ++i)
    r[i] = kFloat ? __builtin_fmaf(a[i], b[i], c[i]) : __builtin_fma(a[i], b[i], c[i]);
  return r;
#else
  (void)kFloat;
  return a * b + c;  // no FMA in this unit
#endif
}

// ---- Activations ----------------------------------------------------------
//
// exp by Cody-Waite range reduction, x = n ln2 + r with |r| <= ln2/2, and a
// degree-7 Taylor polynomial for expm1(r) (truncation < 2e-8 relative), so
// exp(x) = 2^n (1 + p) and expm1(x) = 2^n p + (2^n - 1): for n = 0 that is p
// itself, accurate for tiny x, where exp(x) - 1 would cancel. Inputs are
// clamped to [-87, 88] (2^n stays a normal float); every activation below
// saturates long before that.

typedef int IVec __attribute__((vector_size(STRIDE_VECTOR_BYTES), aligned(4), may_alias));

inline Vec Min(Vec a, Vec b) { return a < b ? a : b; }
inline Vec Max(Vec a, Vec b) { return a > b ? a : b; }

struct ExpParts {
  Vec scale;  // 2^n
  Vec p;      // expm1(r)
};

__attribute__((always_inline)) inline ExpParts SplitExp(Vec x) {
  x = Min(Max(x, Splat(-87.0f)), Splat(88.0f));
  // Round x / ln2 to an integer by adding 1.5 * 2^23: the integer lands in
  // the low mantissa bits.
  const Vec shifter = Splat(12582912.0f);
  const Vec t = MulAdd(x, Splat(1.44269504088896341f), shifter);
  const Vec n = t - shifter;
  const Vec r = MulAdd(-n, Splat(-2.12194440e-4f), MulAdd(-n, Splat(0.693359375f), x));
  Vec q = Splat(1.0f / 5040.0f);
  q = MulAdd(q, r, Splat(1.0f / 720.0f));
  q = MulAdd(q, r, Splat(1.0f / 120.0f));
  q = MulAdd(q, r, Splat(1.0f / 24.0f));
  q = MulAdd(q, r, Splat(1.0f / 6.0f));
  q = MulAdd(q, r, Splat(0.5f));
  ExpParts e;
  e.p = MulAdd(q * r, r, r);
  const IVec bits = (reinterpret_cast<const IVec&>(t) - 0x4B400000 + 127) << 23;
  e.scale = reinterpret_cast<const Vec&>(bits);
  return e;
}

inline Vec Exp(Vec x) {
  const ExpParts e = SplitExp(x);
  return MulAdd(e.scale, e.p, e.scale);
}

inline Vec Expm1(Vec x) {
  const ExpParts e = SplitExp(x);
  return MulAdd(e.scale, e.p, e.scale - Splat(1.0f));
}

// log1p(t) for t in [0, 1]: 2 atanh(s), s = t / (2 + t) in [0, 1/3], by its
// series to s^15 (truncation < 2e-9 relative); no cancellation for small t.
inline Vec Log1pUnit(Vec t) {
  const Vec s = t / (Splat(2.0f) + t);
  const Vec z = s * s;
  Vec q = Splat(1.0f / 15.0f);
  q = MulAdd(q, z, Splat(1.0f / 13.0f));
  q = MulAdd(q, z, Splat(1.0f / 11.0f));
  q = MulAdd(q, z, Splat(1.0f / 9.0f));
  q = MulAdd(q, z, Splat(1.0f / 7.0f));
  q = MulAdd(q, z, Splat(1.0f / 5.0f));
  q = MulAdd(q, z, Splat(1.0f / 3.0f));
  const Vec s2 = Splat(2.0f) * s;
  return MulAdd(s2, q * z, s2);
}

inline Vec Abs(Vec x) { return x < Vec{} ? -x : x; }

__attribute__((always_inline)) inline Vec Activate(Epilogue e, Vec v, Vec alpha) {
  const Vec zero{};
  switch (e) {
    case Epilogue::kNone:
      return v;
    case Epilogue::kRelu:
      return v > zero ? v : zero;
    case Epilogue::kLeakyRelu:
      return v > zero ? v : v * alpha;
    case Epilogue::kElu:
      return v > zero ? v : alpha * Expm1(v);
    case Epilogue::kSigmoid: {
      // e = exp(-|x|) <= 1: no overflow, and small outputs stay accurate.
      const Vec ex = Exp(-Abs(v));
      const Vec inv = Splat(1.0f) / (Splat(1.0f) + ex);
      return v < zero ? ex * inv : inv;
    }
    case Epilogue::kSoftplus: {
      // log(1 + e^x) = max(x, 0) + log1p(e^-|x|); PyTorch returns x above 20.
      const Vec y = Max(v, zero) + Log1pUnit(Exp(-Abs(v)));
      return v > Splat(20.0f) ? v : y;
    }
    case Epilogue::kTanh: {
      // tanh|x| = expm1(2|x|) / (expm1(2|x|) + 2); 1 in float beyond 9.
      const Vec m = Expm1(Splat(2.0f) * Min(Abs(v), Splat(9.0f)));
      const Vec y = m / (m + Splat(2.0f));
      return v < zero ? -y : y;
    }
  }
  return v;
}

void ActivateArray(Epilogue e, float alpha, const float* in, float* out, std::int64_t n) noexcept {
  const Vec a = Splat(alpha);
  std::int64_t i = 0;
  for (; i + kLanes <= n; i += kLanes) Store(out + i, Activate(e, Load(in + i), a));
  if (i < n) {  // the tail through a full vector
    float tail[kLanes] = {};
    for (std::int64_t j = i; j < n; ++j) tail[j - i] = in[j];
    Store(tail, Activate(e, Load(tail), a));
    for (std::int64_t j = i; j < n; ++j) out[j] = tail[j - i];
  }
}

// fn(std::integral_constant<Epilogue, e>{}): a kernel with its epilogue as
// a constant compiles to registers; a switch per vector inside its loops
// keeps the vectors in memory.
template <typename Fn>
void WithEpilogue(Epilogue e, const Fn& fn) {
  switch (e) {
    case Epilogue::kNone:
      return fn(std::integral_constant<Epilogue, Epilogue::kNone>{});
    case Epilogue::kRelu:
      return fn(std::integral_constant<Epilogue, Epilogue::kRelu>{});
    case Epilogue::kLeakyRelu:
      return fn(std::integral_constant<Epilogue, Epilogue::kLeakyRelu>{});
    case Epilogue::kElu:
      return fn(std::integral_constant<Epilogue, Epilogue::kElu>{});
    case Epilogue::kSigmoid:
      return fn(std::integral_constant<Epilogue, Epilogue::kSigmoid>{});
    case Epilogue::kSoftplus:
      return fn(std::integral_constant<Epilogue, Epilogue::kSoftplus>{});
    case Epilogue::kTanh:
      return fn(std::integral_constant<Epilogue, Epilogue::kTanh>{});
  }
}

// ---- Compact outputs (ConvArgs::out_w) --------------------------------------
//
// A vector of wide pixels q, q + 1, ... starting at column c of row r spans
// at most two rows (row stride rs >= kLanes): lanes [0, n0) land at
// at0 + lane (row r), lanes [b1, e1) at at1 + lane (row r + 1), the lanes in
// the unused columns [w, rs) nowhere. at1 + b1 = (r + 1) w >= 0, and with
// w >= kLanes at1 >= 0 too.
struct Runs {
  std::int64_t at0, at1;
  int n0, b1, e1;
};

inline int ClampLanes(std::int64_t n) {
  return static_cast<int>(std::max<std::int64_t>(0, std::min<std::int64_t>(kLanes, n)));
}

// `end`: ConvArgs::out_end (0: none).
inline Runs RunsAt(std::int64_t q, std::int64_t r, std::int64_t c, std::int64_t rs, int w,
                   std::int64_t end) {
  const std::int64_t d = rs - w;
  Runs u{q - r * d, q - (r + 1) * d, ClampLanes(w - c), ClampLanes(rs - c), ClampLanes(rs + w - c)};
  if (end > 0) {
    u.n0 = std::min(u.n0, ClampLanes(end - u.at0));
    u.e1 = std::min(u.e1, ClampLanes(end - u.at1));
  }
  return u;
}

#if STRIDE_VECTOR_BYTES == 64 && defined(__AVX512F__)
inline __mmask16 LaneMask(int b, int e) {
  return e > b ? static_cast<__mmask16>(((1u << e) - 1u) & ~((1u << b) - 1u)) : 0;
}
#endif

// The lanes of `v` (floats, or 32-bit words as a Vec's bits) to their places
// in `plane`.
template <typename T>
inline void StoreRuns(T* plane, const Runs& u, Vec v) {
  static_assert(sizeof(T) == 4, "floats or words");
  if (u.n0 == kLanes) {
    *reinterpret_cast<Vec*>(plane + u.at0) = v;
    return;
  }
#if STRIDE_VECTOR_BYTES == 64 && defined(__AVX512F__)
  _mm512_mask_storeu_ps(plane + u.at0, LaneMask(0, u.n0), (__m512)v);
  if (u.e1 > u.b1) _mm512_mask_storeu_ps(plane + u.at1, LaneMask(u.b1, u.e1), (__m512)v);
#else
  float lanes[kLanes];
  Store(lanes, v);
  std::memcpy(plane + u.at0, lanes, sizeof(float) * u.n0);
  if (u.e1 > u.b1) std::memcpy(plane + u.at1 + u.b1, lanes + u.b1, sizeof(float) * (u.e1 - u.b1));
#endif
}

// NC x NP vectors of a tile at pixel p into the planes from `base` (one per
// channel, `plane` apart): wide at p, or compact when out_w > 0.
template <typename T, int NC, int NP>
inline void StoreTile(const ConvArgs& a, T* base, std::int64_t p, const Vec (&y)[NC][NP]) {
  if (a.out_w == 0) {
    for (int c = 0; c < NC; ++c)
      for (int j = 0; j < NP; ++j)
        *reinterpret_cast<Vec*>(base + c * a.out_plane + p + j * kLanes) = y[c][j];
    return;
  }
  std::int64_t r = p / a.in_rs, col = p - r * a.in_rs;
  for (int j = 0; j < NP; ++j) {
    const Runs u = RunsAt(p + j * kLanes, r, col, a.in_rs, a.out_w, a.out_end);
    for (int c = 0; c < NC; ++c) StoreRuns(base + c * a.out_plane, u, y[c][j]);
    col += kLanes;
    while (col >= a.in_rs) col -= a.in_rs, ++r;
  }
}

// NC output channels (a slice of one packed block starting at channel c0)
// times NP vectors of pixels, accumulated in registers.
// kAcc: ConvArgs::accumulate, as a constant (a run-time test here made
// every bf16 map pass 6% slower, though its tiles are another function).
template <int NC, int NP, Epilogue E, bool kAcc = false>
inline void ConvTile(const ConvArgs& a, int block, int c0, std::int64_t p) noexcept {
  Vec acc[NC][NP];
  const float* bias = a.bias + block * kBlock + c0;
  if constexpr (kAcc) {
    const float* from = a.out + static_cast<std::int64_t>(block * kBlock + c0) * a.out_plane + p;
    for (int c = 0; c < NC; ++c)
      for (int j = 0; j < NP; ++j) acc[c][j] = Load(from + c * a.out_plane + j * kLanes);
  } else {
    for (int c = 0; c < NC; ++c)
      for (int j = 0; j < NP; ++j) acc[c][j] = Splat(bias[c]);
  }
  const float* w =
      a.weights + static_cast<std::int64_t>(block) * a.in_channels * a.num_taps * kBlock + c0;
  for (int ci = 0; ci < a.in_channels; ++ci) {
    const float* src = a.in + ci * a.in_plane + p;
    for (int t = 0; t < a.num_taps; ++t, w += kBlock) {
      const float* s = src + a.taps[t];
      Vec x[NP];
      for (int j = 0; j < NP; ++j) x[j] = Load(s + j * kLanes);
      for (int c = 0; c < NC; ++c) {
        const Vec b = Splat(w[c]);
        for (int j = 0; j < NP; ++j) acc[c][j] = MulAdd(x[j], b, acc[c][j]);
      }
    }
  }
  const Vec alpha = Splat(a.alpha);
  alignas(kVecAlign) Vec y[NC][NP];
  for (int c = 0; c < NC; ++c)
    for (int j = 0; j < NP; ++j) y[c][j] = Activate(E, acc[c][j], alpha);
  StoreTile(a, a.out + static_cast<std::int64_t>(block * kBlock + c0) * a.out_plane, p, y);
}

// ---- Pooling ------------------------------------------------------------------

// Lanes 0, 2, 4, ... of the pair (a, b): the even columns of 2 kLanes inputs.
struct EvenLanes {
#if defined(__clang__)
  Vec operator()(Vec a, Vec b) const {
    Vec r;
    for (int i = 0; i < kLanes; ++i) r[i] = 2 * i < kLanes ? a[2 * i] : b[2 * i - kLanes];
    return r;
  }
#else
  IVec mask;
  EvenLanes() {
    for (int i = 0; i < kLanes; ++i) mask[i] = 2 * i;
  }
  Vec operator()(Vec a, Vec b) const { return __builtin_shuffle(a, b, mask); }
#endif
};

// Lanes 1, 3, 5, ... of the pair (a, b): the odd columns.
struct OddLanes {
#if defined(__clang__)
  Vec operator()(Vec a, Vec b) const {
    Vec r;
    for (int i = 0; i < kLanes; ++i) r[i] = 2 * i < kLanes ? a[2 * i + 1] : b[2 * i + 1 - kLanes];
    return r;
  }
#else
  IVec mask;
  OddLanes() {
    for (int i = 0; i < kLanes; ++i) mask[i] = 2 * i + 1;
  }
  Vec operator()(Vec a, Vec b) const { return __builtin_shuffle(a, b, mask); }
#endif
};

// S: the stride when 1 or 2 (vector loads), 0 for any other (gathered
// lanes, none past the row's end).
template <int S, bool kMax>
void PoolRowOf(const PoolArgs& a) noexcept {
  const float* const in = a.in;
  float* const out = a.out;
  const std::int64_t rs = a.in_rs;
  const int ow = a.ow, k = a.k, stride = S > 0 ? S : a.stride;
  const Epilogue epilogue = a.epilogue;
  const Vec alpha = Splat(a.alpha);
  const Vec inv = Splat(1.0f / static_cast<float>(k * k));
  const EvenLanes even;
  for (int x = 0; x < ow; x += kLanes) {
    const int n = ow - x;
    Vec acc = kMax ? Splat(-__builtin_inff()) : Vec{};
    for (int ky = 0; ky < k; ++ky) {
      const float* r = in + ky * rs + static_cast<std::int64_t>(x) * stride;
      for (int kx = 0; kx < k; ++kx) {
        Vec v;
        if constexpr (S == 1) {
          v = Load(r + kx);
        } else if constexpr (S == 2) {
          v = even(Load(r + kx), Load(r + kx + kLanes));
        } else {
          v = Vec{};
          for (int i = 0; i < kLanes && i < n; ++i)
            v[i] = r[kx + static_cast<std::int64_t>(i) * stride];
        }
        acc = kMax ? Max(acc, v) : acc + v;
      }
    }
    if (!kMax) acc *= inv;
    acc = Activate(epilogue, acc, alpha);
    if (n >= kLanes) {
      Store(out + x, acc);
    } else {
      for (int i = 0; i < n; ++i) out[x + i] = acc[i];
    }
  }
}

void PoolRow(const PoolArgs& a) noexcept {
  if (a.stride == 1) return a.max ? PoolRowOf<1, true>(a) : PoolRowOf<1, false>(a);
  if (a.stride == 2) return a.max ? PoolRowOf<2, true>(a) : PoolRowOf<2, false>(a);
  return a.max ? PoolRowOf<0, true>(a) : PoolRowOf<0, false>(a);
}

// ---- Motion features ----------------------------------------------------------
//
// MotionFeatures (cost_model.cc) over kDLanes edges at once in double: atan2
// and sin/cos by range reduction and Taylor polynomials, each accurate to
// ~1e-15, so the float features are libm's but for a rare last-bit tie.

typedef double DVec __attribute__((vector_size(STRIDE_VECTOR_BYTES), aligned(8), may_alias));
typedef long long LVec __attribute__((vector_size(STRIDE_VECTOR_BYTES), aligned(8), may_alias));
constexpr int kDLanes = STRIDE_VECTOR_BYTES / 8;

inline DVec DSplat(double x) { return x - DVec{}; }
inline DVec DAbs(DVec x) { return x < DVec{} ? -x : x; }
// Round to nearest (ties away; the exact tie never matters here) by the
// 1.5 * 2^52 shift, valid for |x| < 2^51.
inline DVec DRound(DVec x) {
  const DVec shifter = DSplat(6755399441055744.0);
  return (x + shifter) - shifter;
}
// DRound(a * b), the product unrounded (one FMA where the unit has it).
inline DVec DRoundProduct(DVec a, DVec b) {
  const DVec shifter = DSplat(6755399441055744.0);
  return MulAdd(a, b, shifter) - shifter;
}

constexpr double kPi = 3.141592653589793238462643383279502884;

// sin and cos of x, |x| <= 1e5 (callers check): x = q pi/2 + r, |r| <= pi/4,
// pi/2 in three parts (fdlibm's) so r is exact to ~1e-16. Returned by value:
// clang (14) stores through a `DVec&` with the vector's natural alignment,
// not the typedef's 8, which faults on an 8-aligned stack slot (seen under
// ASan, whose stack layout honours the 8).
struct DSinCosResult {
  DVec s, c;
};
inline DSinCosResult DSinCos(DVec x) {
  const DVec q = DRoundProduct(x, DSplat(0.63661977236758134308));
  const DVec r = MulAdd(
      -q, DSplat(2.02226624879595063154e-21),
      MulAdd(-q, DSplat(6.07710050630396597660e-11), MulAdd(-q, DSplat(1.57079632673412561417e+00), x)));
  const DVec z = r * r;
  // sin r = r (1 - z/3! + z^2/5! - ... - z^7/15!), cos r = 1 - z/2! + ... + z^8/16!
  DVec ps = DSplat(-1.0 / 1307674368000.0);
  ps = MulAdd(ps, z, DSplat(1.0 / 6227020800.0));
  ps = MulAdd(ps, z, DSplat(-1.0 / 39916800.0));
  ps = MulAdd(ps, z, DSplat(1.0 / 362880.0));
  ps = MulAdd(ps, z, DSplat(-1.0 / 5040.0));
  ps = MulAdd(ps, z, DSplat(1.0 / 120.0));
  ps = MulAdd(ps, z, DSplat(-1.0 / 6.0));
  const DVec sr = MulAdd(r, ps * z, r);
  DVec pc = DSplat(1.0 / 20922789888000.0);
  pc = MulAdd(pc, z, DSplat(-1.0 / 87178291200.0));
  pc = MulAdd(pc, z, DSplat(1.0 / 479001600.0));
  pc = MulAdd(pc, z, DSplat(-1.0 / 3628800.0));
  pc = MulAdd(pc, z, DSplat(1.0 / 40320.0));
  pc = MulAdd(pc, z, DSplat(-1.0 / 720.0));
  pc = MulAdd(pc, z, DSplat(1.0 / 24.0));
  pc = MulAdd(pc, z, DSplat(-0.5));
  const DVec cr = MulAdd(pc, z, DSplat(1.0));
  const LVec quadrant = __builtin_convertvector(q, LVec) & 3;
  const LVec zero{};
  const DVec s0 = (quadrant & 1) != zero ? cr : sr;  // sin: sr, cr, -sr, -cr
  const DVec c0 = (quadrant & 1) != zero ? sr : cr;  // cos: cr, -sr, -cr, sr
  return {(quadrant & 2) != zero ? -s0 : s0, ((quadrant + 1) & 2) != zero ? -c0 : c0};
}

// atan2(y, x) with atan2(+-0, +0) = +-0 and atan2(+-0, x < 0) = +-pi, as libm.
inline DVec DAtan2(DVec y, DVec x) {
  const DVec ax = DAbs(x), ay = DAbs(y);
  const DVec mx = ax > ay ? ax : ay, mn = ax > ay ? ay : ax;
  const DVec a = mx > DVec{} ? mn / mx : DVec{};
  // atan a = pi/4 + atan((a - 1) / (a + 1)) above tan(pi/8): |t| <= 0.4143.
  const auto big = a > DSplat(0.41421356237309504880);
  const DVec t = big ? (a - DSplat(1.0)) / (a + DSplat(1.0)) : a;
  const DVec z = t * t;
  DVec p = DSplat(-1.0 / 31.0);
  for (int k = 14; k >= 1; --k) p = MulAdd(p, z, DSplat((k % 2 ? -1.0 : 1.0) / (2 * k + 1)));
  DVec r = (big ? DSplat(kPi / 4) : DVec{}) + MulAdd(t, p * z, t);
  r = ay > ax ? DSplat(kPi / 2) - r : r;
  r = x < DVec{} ? DSplat(kPi) - r : r;
  // The sign of y, -0 included (y == 0 && 1/y < 0 is -0).
  const LVec yb = reinterpret_cast<const LVec&>(y);
  return yb < LVec{} ? -r : r;
}

void MotionFeaturesBatch(const float* edges, std::int64_t n, float* out,
                         std::int64_t plane) noexcept {
  for (std::int64_t b0 = 0; b0 < n; b0 += kDLanes) {
    const int lanes = static_cast<int>(std::min<std::int64_t>(kDLanes, n - b0));
    DVec e[6];
    for (int c = 0; c < 6; ++c)
      for (int i = 0; i < kDLanes; ++i)
        e[c][i] = edges[6 * (b0 + std::min(i, lanes - 1)) + c];  // the tail repeats the last edge
    bool in_range = true;
    for (int i = 0; i < kDLanes; ++i)
      in_range = in_range && std::abs(e[2][i]) <= 1e5 && std::abs(e[5][i]) <= 1e5;
    if (!in_range) {  // far-wound yaws: libm's reduction
      for (int i = 0; i < lanes; ++i) {
        double f[10];
        ::stride::inference::MotionFeatures(edges + 6 * (b0 + i), f);
        for (int c = 0; c < 10; ++c) out[c * plane + b0 + i] = static_cast<float>(f[c]);
      }
      continue;
    }
    const DVec dx = e[3] - e[0], dy = e[4] - e[1], yaw = e[2];
    // WrapAngle: remainder(d, 2 pi) (exact: one rounding of d - q 2pi), then
    // (-pi, pi].
    const DVec d = e[5] - e[2];
    const DVec two_pi = DSplat(2.0 * kPi);
    DVec dyaw = MulAdd(-DRoundProduct(d, DSplat(1.0 / (2.0 * kPi))), two_pi, d);
    dyaw = dyaw > DSplat(kPi) ? dyaw - two_pi : dyaw;
    dyaw = dyaw <= DSplat(-kPi) ? dyaw + two_pi : dyaw;
    DVec f[10];
    f[0] = dx, f[1] = dy;
    f[2] = MulAdd(dx, dx, dy * dy);
    for (int i = 0; i < kDLanes; ++i) f[2][i] = std::sqrt(f[2][i]);
    f[3] = DAtan2(dy, dx);
    f[4] = dyaw;
    const DSinCosResult dyaw_sc = DSinCos(dyaw);
    f[6] = dyaw_sc.s, f[5] = dyaw_sc.c;
    f[7] = yaw;
    const DSinCosResult yaw_sc = DSinCos(yaw);
    f[9] = yaw_sc.s, f[8] = yaw_sc.c;
    for (int c = 0; c < 10; ++c)
      for (int i = 0; i < lanes; ++i) out[c * plane + b0 + i] = static_cast<float>(f[c][i]);
  }
}

// One output pixel p of every channel of G blocks from b0, each block's 8
// channels in one vector: for a handful of pixels (a single-edge query) this
// does 1/48 of the work of a full tile. Each sum is one chain of
// multiply-adds, in ConvTile's order (so the same bits); the G blocks' chains
// run side by side, as one chain would wait on each multiply-add's latency.
typedef float Vec8 __attribute__((vector_size(kBlock * 4), aligned(4), may_alias));

template <int G>
inline void ConvPixelBlocks(const ConvArgs& a, int b0, std::int64_t p) noexcept {
  const std::int64_t block_weights = static_cast<std::int64_t>(a.in_channels) * a.num_taps * kBlock;
  const float* w = a.weights + b0 * block_weights;
  // The sums' first terms: the bias, or the output's values (accumulate).
  alignas(32) float v[G][kLanes > kBlock ? kLanes : kBlock] = {};
  float* const dst = a.out + static_cast<std::int64_t>(b0 * kBlock) * a.out_plane + p;
  for (int g = 0; g < G; ++g)
    for (int c = 0; c < kBlock; ++c)
      v[g][c] = a.accumulate ? dst[(g * kBlock + c) * a.out_plane] : a.bias[(b0 + g) * kBlock + c];
#if STRIDE_VECTOR_BYTES >= 32
  Vec8 acc[G];
  for (int g = 0; g < G; ++g) acc[g] = *reinterpret_cast<const Vec8*>(v[g]);
  for (int ci = 0; ci < a.in_channels; ++ci) {
    const float* src = a.in + ci * a.in_plane + p;
    for (int t = 0; t < a.num_taps; ++t, w += kBlock) {
      const Vec8 x = src[a.taps[t]] - Vec8{};
      for (int g = 0; g < G; ++g)
        acc[g] = MulAdd(x, *reinterpret_cast<const Vec8*>(w + g * block_weights), acc[g]);
    }
  }
  for (int g = 0; g < G; ++g) *reinterpret_cast<Vec8*>(v[g]) = acc[g];
#else
  // Vectors narrower than the 8 channels (and a Vec8 would be passed by value
  // unlike the ABI without AVX says): each block in Vec pieces, lane by lane
  // the same arithmetic.
  constexpr int kPieces = kBlock / kLanes;
  Vec acc[G][kPieces];
  for (int g = 0; g < G; ++g)
    for (int i = 0; i < kPieces; ++i) acc[g][i] = Load(v[g] + i * kLanes);
  for (int ci = 0; ci < a.in_channels; ++ci) {
    const float* src = a.in + ci * a.in_plane + p;
    for (int t = 0; t < a.num_taps; ++t, w += kBlock) {
      const Vec x = Splat(src[a.taps[t]]);
      for (int g = 0; g < G; ++g)
        for (int i = 0; i < kPieces; ++i)
          acc[g][i] = MulAdd(x, Load(w + g * block_weights + i * kLanes), acc[g][i]);
    }
  }
  for (int g = 0; g < G; ++g)
    for (int i = 0; i < kPieces; ++i) Store(v[g] + i * kLanes, acc[g][i]);
#endif
  for (int g = 0; g < G; ++g)
    for (int i = 0; i < kBlock; i += kLanes)
      Store(v[g] + i, Activate(a.epilogue, Load(v[g] + i), Splat(a.alpha)));
  std::int64_t at = p;
  if (a.out_w > 0) {  // compact: pixels in the unused columns go nowhere
    const std::int64_t r = p / a.in_rs, col = p - r * a.in_rs;
    if (col >= a.out_w) return;
    at = r * a.out_w + col;
    if (a.out_end > 0 && at >= a.out_end) return;
  }
  float* const to = dst + (at - p);
  for (int g = 0; g < G; ++g)
    for (int c = 0; c < kBlock; ++c) to[(g * kBlock + c) * a.out_plane] = v[g][c];
}

// Every block of output pixel p, four at a time.
inline void ConvPixel(const ConvArgs& a, std::int64_t p) noexcept {
  int b0 = 0;
  for (; b0 + 4 <= a.blocks; b0 += 4) ConvPixelBlocks<4>(a, b0, p);
  switch (a.blocks - b0) {
    case 3:
      return ConvPixelBlocks<3>(a, b0, p);
    case 2:
      return ConvPixelBlocks<2>(a, b0, p);
    case 1:
      return ConvPixelBlocks<1>(a, b0, p);
    default:
      return;
  }
}

#if defined(__AVX512BF16__) && STRIDE_VECTOR_BYTES == 64
// StoreTile out of line, for the bf16 tiles: inlined (as GCC chose in
// some builds of the library and not in others) the bf16 map pass ran 5-7%
// slower (stride_net 1.62 -> 1.75 ms on an AMD EPYC).
template <typename T, int NC, int NP>
__attribute__((noinline)) void StoreTileApart(const ConvArgs& a, T* base, std::int64_t p,
                                              const Vec (&y)[NC][NP]) {
  StoreTile(a, base, p, y);
}

// ---- bf16 dot products (AVX512-BF16) ------------------------------------------
//
// ConvTile on pair operands (ConvArgs::in_pairs, weight_pairs): one 32-bit
// word holds two bf16 values along the reduction (input channels 2k and
// 2k + 1 at one pixel and tap), so one vdpbf16ps does two multiply-adds per
// lane into the fp32 accumulator: half the instructions of the fp32 tile,
// and half the bytes read.
//
// kTaps: a.num_taps as a constant (0: read at run time), so that the
// compiler unrolls the 3 x 3 and 2 x 2 layers' tap loops whole.
template <int NC, int NP, Epilogue E, int kTaps = 0>
inline void ConvTileBf16(const ConvArgs& a, int block, int c0, std::int64_t p) noexcept {
  __m512 acc[NC][NP];
  const float* bias = a.bias + block * kBlock + c0;
  for (int c = 0; c < NC; ++c)
    for (int j = 0; j < NP; ++j) acc[c][j] = _mm512_set1_ps(bias[c]);
  const int pairs = (a.in_channels + 1) / 2;
  const std::uint32_t* w =
      a.weight_pairs + static_cast<std::int64_t>(block) * pairs * a.num_taps * kBlock + c0;
  const int taps = kTaps > 0 ? kTaps : a.num_taps;
  for (int cp = 0; cp < pairs; ++cp) {
    const std::uint32_t* src = a.in_pairs + cp * a.in_plane + p;
#pragma GCC unroll 9
    for (int t = 0; t < taps; ++t, w += kBlock) {
      const std::uint32_t* s = src + a.taps[t];
      __m512bh x[NP];
      for (int j = 0; j < NP; ++j) x[j] = (__m512bh)_mm512_loadu_si512(s + j * kLanes);
      for (int c = 0; c < NC; ++c) {
        const __m512bh b = (__m512bh)_mm512_set1_epi32(static_cast<int>(w[c]));
        for (int j = 0; j < NP; ++j) acc[c][j] = _mm512_dpbf16_ps(acc[c][j], x[j], b);
      }
    }
  }
  const Vec alpha = Splat(a.alpha);
  alignas(kVecAlign) Vec y[NC][NP];
  for (int c = 0; c < NC; ++c)
    for (int j = 0; j < NP; ++j) y[c][j] = Activate(E, (Vec)acc[c][j], alpha);
  if (a.out != nullptr)
    StoreTileApart(a, a.out + static_cast<std::int64_t>(block * kBlock + c0) * a.out_plane, p, y);
  if (a.out_pairs != nullptr) {
    // Channels (c, c + 1) to one vector of 32 bf16, [c's 16 | c + 1's 16]
    // (vcvtne2ps2bf16, round to nearest even as PackBf16Pairs), then
    // interleaved into words, c in the low half (vpermw). Channels past the
    // layer's last pair no plane; an odd last channel pairs with zeros.
    static_assert(NC == 1 || NC % 2 == 0, "pairs start at an even channel");
    const int first = block * kBlock + c0;
    const int have = a.channels > 0 ? std::min(NC, a.channels - first) : NC;
    const __m512i order = _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9,
                                           24, 8, 23, 7, 22, 6, 21, 5, 20, 4, 19, 3, 18, 2, 17,
                                           1, 16, 0);
    auto channel = [&](int c, int j) {
      return c < have ? (__m512)y[c < NC ? c : 0][j] : _mm512_setzero_ps();
    };
    constexpr int kPairs = (NC + 1) / 2;
    alignas(kVecAlign) Vec words[kPairs][NP];
    for (int c = 0; c < NC; c += 2)
      for (int j = 0; j < NP; ++j) {
        const __m512i both = (__m512i)_mm512_cvtne2ps_pbh(channel(c + 1, j), channel(c, j));
        words[c / 2][j] = (Vec)_mm512_permutexvar_epi16(order, both);
      }
    std::uint32_t* base = a.out_pairs + static_cast<std::int64_t>(first / 2) * a.out_plane;
    if ((have + 1) / 2 == kPairs) {
      StoreTileApart(a, base, p, words);
    } else {  // the layer's last pairs: no plane past them
      for (int c = 0; c < (have + 1) / 2; ++c) {
        const Vec(&one)[1][NP] = *reinterpret_cast<const Vec(*)[1][NP]>(&words[c]);
        StoreTileApart(a, base + c * a.out_plane, p, one);
      }
    }
  }
}

// Two fp32 planes to bf16 pairs, rounded to nearest even (vcvtneps2bf16).
// The zero-masking forms throughout: GCC's unmasked ones start from an
// "undefined" register that -Wmaybe-uninitialized reports.
void PackBf16Pairs(const float* lo, const float* hi, std::int64_t n, std::uint32_t* out) noexcept {
  auto half = [](const float* src, __mmask16 m) {
    return _mm512_maskz_cvtepu16_epi32(
        m, (__m256i)_mm512_maskz_cvtneps_pbh(m, _mm512_maskz_loadu_ps(m, src)));
  };
  for (std::int64_t i = 0; i < n; i += kLanes) {
    const __mmask16 m = n - i >= kLanes ? __mmask16(0xffff) : __mmask16((1u << (n - i)) - 1);
    __m512i word = half(lo + i, m);
    if (hi != nullptr)
      word = _mm512_or_si512(word, _mm512_maskz_slli_epi32(m, half(hi + i, m), 16));
    _mm512_mask_storeu_epi32(out + i, m, word);
  }
}
#else  // no bf16 dot products in this unit: ConvOf<true> is never made
template <int NC, int NP, Epilogue E, int kTaps = 0>
inline void ConvTileBf16(const ConvArgs&, int, int, std::int64_t) noexcept {}
#endif

// ---- Conv with a 2 x 2, stride-2 pool in registers --------------------------
//
// NC channels of one block at kLanes pooled columns from x0 of pooled row y:
// the conv outputs of 2 kLanes columns on 2 rows, in 4 vectors per channel,
// accumulated as ConvTile does (bias, then input channels, then taps, one
// MulAdd each), then pooled as PoolRowOf<2> does (row 0's even and odd
// columns, then row 1's): the same bits as the conv stored and pooled.
// kTaps, kCin: a.num_taps and a.in_channels as constants (0: read at run
// time). stride_net's first layer (3 x 3 taps of one channel) unrolled
// whole: 0.145 -> 0.12 ms, the loop's bookkeeping having cost as much as a
// third of its multiply-adds. Only a constant count is unrolled: unrolling
// a run-time count made stride_small's pooled conv (24 channels) 3% slower.
template <int NC, bool kMax, bool kPre, Epilogue kPool, int kTaps = 0, int kCin = 0>
inline void ConvPool2Tile(const ConvPoolArgs& pa, int block, int c0, int y, int x0,
                          const EvenLanes& even, const OddLanes& odd) noexcept {
  const ConvArgs& a = pa.conv;
  const std::int64_t rs = pa.in_rs;
  alignas(kVecAlign) Vec acc[NC][4];
  const float* bias = a.bias + block * kBlock + c0;
  for (int c = 0; c < NC; ++c)
    for (int j = 0; j < 4; ++j) acc[c][j] = Splat(bias[c]);
  const float* w =
      a.weights + static_cast<std::int64_t>(block) * a.in_channels * a.num_taps * kBlock + c0;
  const std::int64_t p = 2 * y * rs + 2 * static_cast<std::int64_t>(x0);
  // One tap: 4 vectors of inputs times NC weights.
  auto tap = [&](const float* s, const float* wt) __attribute__((always_inline)) {
    const Vec x[4] = {Load(s), Load(s + kLanes), Load(s + rs), Load(s + rs + kLanes)};
    for (int c = 0; c < NC; ++c) {
      const Vec b = Splat(wt[c]);
      for (int j = 0; j < 4; ++j) acc[c][j] = MulAdd(x[j], b, acc[c][j]);
    }
  };
  const int cin = kCin > 0 ? kCin : a.in_channels;
  for (int ci = 0; ci < cin; ++ci) {
    const float* src = a.in + ci * a.in_plane + p;
    if constexpr (kTaps > 0) {
#pragma GCC unroll 9
      for (int t = 0; t < kTaps; ++t, w += kBlock) tap(src + a.taps[t], w);
    } else {
      for (int t = 0; t < a.num_taps; ++t, w += kBlock) tap(src + a.taps[t], w);
    }
  }
  if constexpr (kPre) {
    const Vec alpha = Splat(a.alpha);
    for (int c = 0; c < NC; ++c)
      for (int j = 0; j < 4; ++j) acc[c][j] = Activate(a.epilogue, acc[c][j], alpha);
  }
  alignas(kVecAlign) Vec r[NC];
  for (int c = 0; c < NC; ++c) {
    alignas(kVecAlign) const Vec parts[4] = {even(acc[c][0], acc[c][1]), odd(acc[c][0], acc[c][1]),
                          even(acc[c][2], acc[c][3]), odd(acc[c][2], acc[c][3])};
    r[c] = kMax ? Splat(-__builtin_inff()) : Vec{};
    for (const Vec& part : parts) r[c] = kMax ? Max(r[c], part) : r[c] + part;
    if (!kMax) r[c] *= Splat(0.25f);
  }
  const Vec pool_alpha = Splat(pa.alpha);
  for (int c = 0; c < NC; ++c) r[c] = Activate(kPool, r[c], pool_alpha);
  const int n = pa.ow - x0;
  float* dst =
      a.out + static_cast<std::int64_t>(block * kBlock + c0) * a.out_plane + y * pa.out_rs + x0;
  for (int c = 0; c < NC; ++c, dst += a.out_plane) {
    if (n >= kLanes) {
      Store(dst, r[c]);
    } else {  // through memory: indexing a lane would keep every vector there
      float tail[kLanes];
      Store(tail, r[c]);
      for (int i = 0; i < n; ++i) dst[i] = tail[i];
    }
  }
}

// Four accumulators per channel: half the channels of a conv tile.
constexpr int kPoolNC = STRIDE_NC >= 2 ? STRIDE_NC / 2 : 1;

// kPre: conv.epilogue is not kNone; kPool: ConvPoolArgs::epilogue. Both
// constants, so that the tile compiles to registers (a switch inside keeps
// its vectors in memory).
template <bool kMax, bool kPre, Epilogue kPool, int kTaps, int kCin>
void ConvPool2Rows(const ConvPoolArgs& pa, int y0, int y1) noexcept {
  const ConvArgs& a = pa.conv;
  const EvenLanes even;
  const OddLanes odd;
  for (int y = y0; y < y1; ++y)
    for (int x0 = 0; x0 < pa.ow; x0 += kLanes)
      for (int block = 0; block < a.blocks; ++block) {
        const int wanted = a.channels > 0 ? std::min(kBlock, a.channels - block * kBlock) : kBlock;
        for (int c0 = 0; c0 < wanted; c0 += kPoolNC)
          ConvPool2Tile<kPoolNC, kMax, kPre, kPool, kTaps, kCin>(pa, block, c0, y, x0, even, odd);
      }
}

template <bool kMax, bool kPre, Epilogue kPool>
void ConvPool2Of(const ConvPoolArgs& pa, int y0, int y1) noexcept {
  if (pa.conv.num_taps == 9 && pa.conv.in_channels == 1)
    return ConvPool2Rows<kMax, kPre, kPool, 9, 1>(pa, y0, y1);
  ConvPool2Rows<kMax, kPre, kPool, 0, 0>(pa, y0, y1);
}

void ConvPool2(const ConvPoolArgs& pa, int y0, int y1) noexcept {
  WithEpilogue(pa.epilogue, [&](auto e) {
    constexpr Epilogue kPool = decltype(e)::value;
    if (pa.conv.epilogue != Epilogue::kNone)
      return pa.max ? ConvPool2Of<true, true, kPool>(pa, y0, y1)
                    : ConvPool2Of<false, true, kPool>(pa, y0, y1);
    return pa.max ? ConvPool2Of<true, false, kPool>(pa, y0, y1)
                  : ConvPool2Of<false, false, kPool>(pa, y0, y1);
  });
}

// ---- 32-point FFT over planes -------------------------------------------------
//
// KernelTable::fft32: per vector of lanes, the 32 complex inputs in
// bit-reversed order, then five radix-2 stages (decimation in time), the
// twiddles e^(-+2 pi i m / 32) rounded from double once.
struct Twiddles32 {
  float c[16], s[16];  // cos and sin of 2 pi m / 32
  Twiddles32() {
    for (int m = 0; m < 16; ++m) {
      c[m] = static_cast<float>(std::cos(6.283185307179586476925286766559 * m / 32));
      s[m] = static_cast<float>(std::sin(6.283185307179586476925286766559 * m / 32));
    }
  }
};

// i with its log2(N) low bits reversed.
template <int N>
constexpr int BitReverse(int i) {
  int r = 0;
  for (int bit = 1, top = N / 2; bit < N; bit *= 2, top /= 2)
    if (i & bit) r |= top;
  return r;
}

// The radix-2 stages of an N-point FFT (N <= 32) on inputs in bit-reversed
// order; e^(-+2 pi i m / N) is Twiddles32 entry m * 32 / N.
template <int N, bool kInverse>
__attribute__((always_inline)) inline void FftStages(Vec* re, Vec* im, const Twiddles32& tw) {
  for (int half = 1; half < N; half *= 2) {
    const int step = 16 / half;  // twiddle m = k * 32 / (2 half)
    for (int start = 0; start < N; start += 2 * half)
      for (int k = 0; k < half; ++k) {
        const int a = start + k, b = a + half;
        Vec tr = re[b], ti = im[b];
        if (k != 0) {
          // w = cos - i sin (forward), cos + i sin (inverse); t = w x[b].
          const Vec wc = Splat(tw.c[k * step]);
          const Vec ws = Splat(kInverse ? tw.s[k * step] : -tw.s[k * step]);
          tr = MulAdd(re[b], wc, -(im[b] * ws));
          ti = MulAdd(re[b], ws, im[b] * wc);
        }
        re[b] = re[a] - tr, im[b] = im[a] - ti;
        re[a] = re[a] + tr, im[a] = im[a] + ti;
      }
  }
}

template <bool kInverse>
void Fft32Of(const float* in, std::int64_t in_plane, float* out, std::int64_t out_plane,
             std::int64_t n, int rows) noexcept {
  static const Twiddles32 tw;
  for (std::int64_t p = 0; p < n; p += kLanes) {
    alignas(kVecAlign) Vec re[32];
    alignas(kVecAlign) Vec im[32];
    for (int i = 0; i < 32; ++i) {
      re[i] = Load(in + BitReverse<32>(i) * in_plane + p);
      im[i] = Load(in + (32 + BitReverse<32>(i)) * in_plane + p);
    }
    FftStages<32, kInverse>(re, im, tw);
    for (int k = 0; k < rows; ++k) {
      Store(out + k * out_plane + p, re[k]);
      Store(out + (rows + k) * out_plane + p, im[k]);
    }
  }
}

void Fft32(const float* in, std::int64_t in_plane, float* out, std::int64_t out_plane,
           std::int64_t n, bool inverse, int rows) noexcept {
  return inverse ? Fft32Of<true>(in, in_plane, out, out_plane, n, rows)
                 : Fft32Of<false>(in, in_plane, out, out_plane, n, rows);
}

// KernelTable::rfft32: the 32 real inputs as 16 complex ones z[m] = x[2m] +
// i x[2m + 1], a 16-point FFT Z, then X[k] = E[k] + e^(-2 pi i k / 32) O[k]
// with E = (Z[k] + conj Z[16 - k]) / 2 and O = (Z[k] - conj Z[16 - k]) / 2i
// the transforms of the even and odd inputs (Z[16] = Z[0]).
void Rfft32(const float* in, std::int64_t in_plane, float* out, std::int64_t out_plane,
            std::int64_t n) noexcept {
  static const Twiddles32 tw;
  const Vec half = Splat(0.5f);
  for (std::int64_t p = 0; p < n; p += kLanes) {
    alignas(kVecAlign) Vec re[16];
    alignas(kVecAlign) Vec im[16];
    for (int m = 0; m < 16; ++m) {
      re[m] = Load(in + 2 * BitReverse<16>(m) * in_plane + p);
      im[m] = Load(in + (2 * BitReverse<16>(m) + 1) * in_plane + p);
    }
    FftStages<16, false>(re, im, tw);
    for (int k = 0; k <= 16; ++k) {
      const int a = k % 16, b = (16 - k) % 16;
      // A = Z[k], B = conj Z[16 - k].
      const Vec er = (re[a] + re[b]) * half, ei = (im[a] - im[b]) * half;
      const Vec orr = (im[a] + im[b]) * half, oi = (re[b] - re[a]) * half;
      Vec xr = er + orr, xi = ei + oi;
      if (k % 16 != 0) {
        // w = cos - i sin of 2 pi k / 32 (k = 16: -1, cos of pi).
        const float c = k < 16 ? tw.c[k] : -1.0f, s = k < 16 ? tw.s[k] : 0.0f;
        const Vec wc = Splat(c), ws = Splat(-s);
        xr = er + MulAdd(orr, wc, -(oi * ws));
        xi = ei + MulAdd(orr, ws, oi * wc);
      } else if (k == 16) {
        xr = er - orr, xi = ei - oi;
      }
      Store(out + (2 * k) * out_plane + p, xr);
      Store(out + (2 * k + 1) * out_plane + p, xi);
    }
  }
}

void Gather(const float* src, std::int64_t src_plane, std::int64_t src_limit, int channels,
            const std::int32_t* at, std::int64_t n, float* dst, std::int64_t dst_plane) noexcept {
  std::int64_t b = 0;
#if STRIDE_VECTOR_BYTES == 64 && defined(__AVX512F__)
  for (; b + kLanes <= n; b += kLanes) {
    // Every lane's cell within 2 vectors from the first lane's (so in the
    // order of the cells): the 32 floats from there, permuted to the lanes.
    const int lo = at[b];
    const __m512i k = _mm512_sub_epi32(_mm512_loadu_si512(at + b), _mm512_set1_epi32(lo));
    if (_mm512_cmplt_epu32_mask(k, _mm512_set1_epi32(2 * kLanes)) == 0xffff &&
        lo + 2 * kLanes <= src_limit) {
      for (int c = 0; c < channels; ++c) {
        const float* s = src + c * src_plane + lo;
        _mm512_storeu_ps(dst + c * dst_plane + b,
                         _mm512_permutex2var_ps(_mm512_loadu_ps(s), k, _mm512_loadu_ps(s + kLanes)));
      }
    } else {
      for (int c = 0; c < channels; ++c)
        for (int l = 0; l < kLanes; ++l)
          dst[c * dst_plane + b + l] = src[c * src_plane + at[b + l]];
    }
  }
#else
  (void)src_limit;
#endif
  for (int c = 0; c < channels; ++c) {
    const float* s = src + c * src_plane;
    float* d = dst + c * dst_plane;
    for (std::int64_t q = b; q < n; ++q) d[q] = s[at[q]];
  }
}

// NC output channels of block `block` from c0 at pixel p: a bf16 tile, or
// an fp32 one starting from the output (kAcc) or from the bias.
template <bool kBf16, int NC, Epilogue E, bool kAcc>
inline void AnyTile(const ConvArgs& a, int block, int c0, std::int64_t p) noexcept {
  if constexpr (kBf16) {
    if (a.num_taps == 9) return ConvTileBf16<NC, STRIDE_NP, E, 9>(a, block, c0, p);
    if (a.num_taps == 4) return ConvTileBf16<NC, STRIDE_NP, E, 4>(a, block, c0, p);
    if (a.num_taps == 1) return ConvTileBf16<NC, STRIDE_NP, E, 1>(a, block, c0, p);
    ConvTileBf16<NC, STRIDE_NP, E>(a, block, c0, p);
  } else {
    ConvTile<NC, STRIDE_NP, E, kAcc>(a, block, c0, p);
  }
}

// Pixel chunks outside, channel blocks inside: a chunk of every input plane
// stays in L2 while all output channels are computed from it.
template <bool kBf16, Epilogue E, bool kAcc>
void ConvChunks(const ConvArgs& a, std::int64_t p_begin, std::int64_t p_end) noexcept {
  constexpr int kPix = STRIDE_NP * kLanes;
  constexpr std::int64_t kChunk = kPix * 32;
  for (std::int64_t chunk = p_begin; chunk < p_end; chunk += kChunk) {
    const std::int64_t chunk_end = std::min(p_end, chunk + kChunk);
    for (int block = 0; block < a.blocks; ++block) {
      // A last block with one wanted channel (the head's scalar outputs)
      // computes only it: 1/8 of the multiply-adds.
      const int wanted = a.channels > 0 ? std::min(kBlock, a.channels - block * kBlock) : kBlock;
      for (std::int64_t p = chunk; p < chunk_end; p += kPix) {
        if (wanted == 1) {
          AnyTile<kBf16, 1, E, kAcc>(a, block, 0, p);
          continue;
        }
        for (int c0 = 0; c0 < wanted; c0 += STRIDE_NC)
          AnyTile<kBf16, STRIDE_NC, E, kAcc>(a, block, c0, p);
      }
    }
  }
}

// E: a.epilogue, as a constant (see WithEpilogue). ConvArgs::accumulate
// (fp32 only) is tested here, once a call, and is a constant in the tiles.
template <bool kBf16, Epilogue E>
void ConvOfWith(const ConvArgs& a, std::int64_t p_begin, std::int64_t p_end) noexcept {
  if constexpr (!kBf16) {
    constexpr int kPix = STRIDE_NP * kLanes;
    if (p_end - p_begin < kPix / 2) {  // a few pixels: per pixel, channels in the vector
      for (std::int64_t p = p_begin; p < p_end; ++p) ConvPixel(a, p);
      return;
    }
    if (a.accumulate) return ConvChunks<false, E, true>(a, p_begin, p_end);
  }
  ConvChunks<kBf16, E, false>(a, p_begin, p_end);
}

template <bool kBf16>
void ConvOf(const ConvArgs& a, std::int64_t p_begin, std::int64_t p_end) noexcept {
  WithEpilogue(a.epilogue, [&](auto e) { ConvOfWith<kBf16, decltype(e)::value>(a, p_begin, p_end); });
}

void Conv(const ConvArgs& a, std::int64_t p_begin, std::int64_t p_end) noexcept {
  ConvOf<false>(a, p_begin, p_end);
}

}  // namespace

const KernelTable& Table() {
  KernelTable t{STRIDE_KERNEL_NAME, &Conv,    STRIDE_NP * kLanes,
                &ActivateArray,     &PoolRow, &MotionFeaturesBatch,
                nullptr,            nullptr,  &ConvPool2,
                &Fft32,             &Rfft32,  &Gather,
                STRIDE_VECTOR_BYTES == 64};
#if defined(__AVX512BF16__) && STRIDE_VECTOR_BYTES == 64
  t.conv_bf16 = &ConvOf<true>;
  t.pack_bf16_pairs = &PackBf16Pairs;
#endif
  static const KernelTable table = t;
  return table;
}

}  // namespace stride::inference::kernels::STRIDE_KERNEL_NS
