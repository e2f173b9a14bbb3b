#pragma once

// Compute kernels of the inference engine, compiled once per instruction set
// (kernels_generic.cc, kernels_avx2.cc, kernels_avx512.cc from the one body in
// kernels_impl.inc) and chosen at run time (kernel_dispatch.cc).
//
// Tensors are channel planes in a "wide" layout: element (c, y, x) of an image
// sits at c * plane_stride + y * row_stride + x. A valid stride-1 convolution
// is then one contiguous loop over the input's flat index p: output (y, x) =
// sum over taps of input[p + tap] with p = y * row_stride + x, so the output
// keeps the input's row stride and the columns x >= output width hold values
// that nothing reads. Every buffer has slack after its last element so a
// vector block may run past the end.

#include <cstddef>
#include <cstdint>
#include <string>

namespace stride::inference::kernels {

/// Channels per packed weight block: weights are stored [block][ci][tap][kBlock].
inline constexpr int kBlock = 8;
/// The least row stride and width of a compact conv output (ConvArgs::out_w):
/// the widest vector, so one spans at most two rows.
inline constexpr int kCompactMinWidth = 16;
/// Floats of slack every buffer keeps after its last element.
inline constexpr std::int64_t kSlack = 128;

/// The activation applied to a conv's output as it is stored (or by
/// KernelTable::activate on its own). `alpha` is LeakyReLU's negative slope
/// or ELU's alpha. Softplus follows PyTorch (beta 1, threshold 20).
enum class Epilogue : int {
  kNone = 0,
  kRelu = 1,
  kLeakyRelu = 2,
  kElu = 3,
  kSigmoid = 4,
  kSoftplus = 5,
  kTanh = 6
};

struct ConvArgs {
  const float* in{nullptr};
  std::int64_t in_plane{0};  ///< input plane stride (floats)
  int in_channels{0};
  const std::int64_t* taps{nullptr};  ///< flat offset of each kernel tap
  int num_taps{0};
  const float* weights{nullptr};  ///< packed [block][ci][tap][kBlock]
  const float* bias{nullptr};     ///< [blocks * kBlock]
  int blocks{0};                  ///< output channel blocks
  int channels{0};  ///< output channels wanted (0: all blocks * kBlock); the rest of the last block
                    ///< may be left unwritten
  float* out{nullptr};
  std::int64_t out_plane{0};
  /// fp32 `conv` with a wide output (out_w 0) only: each sum starts from
  /// the value `out` holds at its place instead of the bias, so a conv over
  /// channels [0, a) stored, then one over [a, c) accumulating, is the conv
  /// over [0, c) to the last bit (the same multiply-adds in the same order).
  bool accumulate{false};
  Epilogue epilogue{Epilogue::kNone};
  float alpha{0.0f};  ///< negative slope of kLeakyRelu, alpha of kElu
  // bf16 path (KernelTable::conv_bf16): both operands as pairs of bf16 along
  // the reduction, one 32-bit word per pair (channel 2k in the low half,
  // 2k + 1 in the high half; an odd count pads with a zero channel). `in`,
  // `weights` above are then unused; in_plane counts words.
  const std::uint32_t* in_pairs{nullptr};      ///< [ceil(in_channels / 2)][pixel]
  const std::uint32_t* weight_pairs{nullptr};  ///< packed [block][ci / 2][tap][kBlock]
  /// conv_bf16 only: the output's channel pairs, laid out as `in_pairs` in
  /// planes of out_plane words, for a next bf16 conv (the same bits as
  /// pack_bf16_pairs of the fp32 output); null for none. With it `out` may be
  /// null: no fp32 output is stored.
  std::uint32_t* out_pairs{nullptr};
  /// Compact output (KernelTable::compact_out) when out_w > 0: pixel
  /// p = y * in_rs + x of the wide layout goes to y * out_w + x of `out`
  /// (and `out_pairs`) when x < out_w, else nowhere. in_rs and out_w are at
  /// least kCompactMinWidth.
  std::int64_t in_rs{0};
  int out_w{0};
  /// Compact outputs: pixels at or past this index of a plane are not stored
  /// (a plane without slack); 0: no bound, the slack takes a tile's overrun.
  std::int64_t out_end{0};
};

/// One output row of a max or average pool (kernel k x k, stride s), with
/// an epilogue applied to the pooled values.
struct PoolArgs {
  const float* in{nullptr};  ///< first input row of the window
  std::int64_t in_rs{0};     ///< input row stride (floats)
  float* out{nullptr};       ///< the output row
  int ow{0};                 ///< output columns
  int k{1}, stride{1};
  bool max{true};  ///< else average
  Epilogue epilogue{Epilogue::kNone};
  float alpha{0.0f};
};

/// A stride-1 conv with a 2 x 2, stride-2 pool fused in registers: pooled
/// row y comes from conv rows 2y and 2y + 1, which never reach memory.
struct ConvPoolArgs {
  ConvArgs conv;          ///< the conv (fp32 operands); conv.out, conv.out_plane: the pooled planes
  std::int64_t in_rs{0};  ///< the input's row stride (floats)
  std::int64_t out_rs{0};              ///< the pooled output's row stride (floats)
  int ow{0};                           ///< pooled columns
  bool max{true};                      ///< else average
  Epilogue epilogue{Epilogue::kNone};  ///< after the pool (conv.epilogue applies before it)
  float alpha{0.0f};
};

struct KernelTable {
  const char* name;
  /// Output pixels [p_begin, p_end) of every output channel block.
  void (*conv)(const ConvArgs& args, std::int64_t p_begin, std::int64_t p_end) noexcept;
  /// Pixels per conv block (p ranges should be multiples of it, except the last).
  int pixel_block;
  /// out[i] = epilogue(in[i]) for i in [0, n); in == out is allowed.
  void (*activate)(Epilogue epilogue, float alpha, const float* in, float* out,
                   std::int64_t n) noexcept;
  /// One pooled output row; reads up to 2 vectors past the window's last
  /// column (every buffer's slack covers it), writes exactly `ow` floats.
  void (*pool_row)(const PoolArgs& args) noexcept;
  /// The 10 motion features (see MotionFeatures in cost_model.h, computed in
  /// double the same way to ~1e-15, then stored as float) of `n` edges
  /// [n x 6] into out[f * plane + b].
  void (*motion_features)(const float* edges, std::int64_t n, float* out,
                          std::int64_t plane) noexcept;
  /// bf16 dot products (AVX512-BF16), fp32 accumulation; same pixels and
  /// epilogue as `conv`, from ConvArgs' pair operands. nullptr in units
  /// compiled without them.
  void (*conv_bf16)(const ConvArgs& args, std::int64_t p_begin, std::int64_t p_end) noexcept;
  /// out[i] = (bf16(hi[i]) << 16) | bf16(lo[i]) for i in [0, n), rounded to
  /// nearest even; `hi` null means zeros. nullptr where conv_bf16 is.
  void (*pack_bf16_pairs)(const float* lo, const float* hi, std::int64_t n,
                          std::uint32_t* out) noexcept;
  /// Pooled rows [y0, y1) of every output channel of ConvPoolArgs; the same
  /// bits as `conv` then `pool_row`. Reads up to 2 vectors past a conv row's
  /// last column, writes exactly `ow` floats per pooled row.
  void (*conv_pool2)(const ConvPoolArgs& args, int y0, int y1) noexcept;
  /// 32-point complex DFTs, one per lane p in [0, n): out[k] = sum_r in[r]
  /// e^(-+2 pi i k r / 32) (e^+ when `inverse`; not normalised), by radix-2
  /// FFT in float. Values are planes, `in`: [re r = 0..31][im r = 0..31] at
  /// in_plane floats apart; `out`: only k < rows stored, [re k < rows][im
  /// k < rows] at out_plane apart. Reads and writes up to a vector past n
  /// in a plane (the planes' slack); in and out must not overlap.
  void (*fft32)(const float* in, std::int64_t in_plane, float* out, std::int64_t out_plane,
                std::int64_t n, bool inverse, int rows) noexcept;
  /// 32-point real DFTs, one per lane p in [0, n): out[2k] + i out[2k + 1]
  /// = sum_c in[c] e^(-2 pi i k c / 32) for k = 0..16 (the other bins are
  /// their conjugates), by a 16-point complex FFT. `in`: 32 planes at
  /// in_plane floats apart; `out`: 34 planes at out_plane. Same slack rule
  /// as fft32.
  void (*rfft32)(const float* in, std::int64_t in_plane, float* out, std::int64_t out_plane,
                 std::int64_t n) noexcept;
  /// dst[c * dst_plane + b] = src[c * src_plane + at[b]] for channels c and
  /// b in [0, n) (the edge head's features of each edge). Reads of a plane
  /// stay below src_limit floats from its start (at[b] < src_limit). Fast
  /// where runs of a vector's edges share a few neighbouring cells (edges
  /// in the order of their cells): AVX-512 permutes two vectors of the
  /// plane instead of loading lane by lane.
  void (*gather)(const float* src, std::int64_t src_plane, std::int64_t src_limit, int channels,
                 const std::int32_t* at, std::int64_t n, float* dst,
                 std::int64_t dst_plane) noexcept;
  /// Whether `conv` and `conv_bf16` should be given compact outputs
  /// (ConvArgs::out_w) rather than have a wide one repacked: true where they
  /// store a vector's part in a row with masked stores. Every unit computes
  /// them correctly; the others store such a vector lane by lane.
  bool compact_out;
};

const KernelTable& GenericKernels();
#if defined(STRIDE_INFERENCE_X86)
const KernelTable& Avx2Kernels();
const KernelTable& Avx512Kernels();
/// The AVX-512F kernels (same bits) plus the AVX512-BF16 dot products.
const KernelTable& Avx512Bf16Kernels();
#endif

/// bf16 of `x`, rounded to nearest even (NaN stays a NaN): the scalar rule
/// that pack_bf16_pairs and the weights' conversion at load follow.
std::uint16_t ToBf16(float x) noexcept;
/// The float a bf16 stands for.
float FromBf16(std::uint16_t b) noexcept;

/// Scalar reference of every epilogue (float, libm): what the vector
/// epilogues are tested against and what PyTorch computes.
float ActivateScalar(Epilogue epilogue, float alpha, float x) noexcept;

/// The kernels named `isa` (generic|avx2|avx512); an empty name means the
/// environment variable STRIDE_INFERENCE_ISA if set, else the widest this CPU
/// has. The CPU is asked once per process; a CostModel calls this once, when
/// it is made, never per query. @throws InputError if the name is unknown or
/// the CPU lacks it.
const KernelTable& SelectKernels(const std::string& isa);

/// What a CostModel runs at a precision.
struct PrecisionChoice {
  const KernelTable* kernels{nullptr};
  bool bf16{false};  ///< bf16 dot products in use (kernels->conv_bf16 set)
  std::string note;  ///< the choice in words; why bf16 fell back to fp32
};
/// Precision "fp32" keeps `fp32`; "bf16" takes the AVX512-BF16 kernels when
/// `fp32` is the avx512 set and the CPU and OS have AVX512-BF16 (cpuid,
/// XCR0), else keeps `fp32` and says why. Never throws.
PrecisionChoice SelectPrecision(const KernelTable& fp32, const std::string& precision);

}  // namespace stride::inference::kernels
