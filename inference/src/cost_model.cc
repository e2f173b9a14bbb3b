#include "stride/inference/cost_model.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

#include "arch.h"
#include "kernels.h"
#include "strict_json.h"
#include "stride/core/error.h"

namespace stride::inference {
namespace {

using arch::Op;
using kernels::kBlock;
using kernels::kSlack;

constexpr const char* kCheckMap = "stride.check.map";
constexpr const char* kCheckEdges = "stride.check.edges";
constexpr const char* kCheckOutput = "stride.check.output";
constexpr const char* kCheckPrefix = "stride.check.";

std::int64_t RoundUp(std::int64_t x, std::int64_t m) { return (x + m - 1) / m * m; }

bool IsFloatDtype(const std::string& d) {
  return d == "F32" || d == "F16" || d == "BF16" || d == "F64";
}

// Runs fn(begin, end) over [0, n) split into `threads` contiguous ranges whose
// boundaries are multiples of `grain`.
// fn(begin, end, k) runs on thread k of at most `threads`.
template <typename Fn>
void ParallelForIndexed(int threads, std::int64_t n, std::int64_t grain, const Fn& fn) {
  const std::int64_t chunks = (n + grain - 1) / grain;
  const int t = static_cast<int>(std::min<std::int64_t>(threads, chunks));
  if (t <= 1) {
    if (n > 0) fn(std::int64_t{0}, n, 0);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(t - 1);
  auto range = [&](int k) {
    const std::int64_t b = chunks * k / t * grain;
    const std::int64_t e = std::min(n, chunks * (k + 1) / t * grain);
    return std::pair<std::int64_t, std::int64_t>{b, e};
  };
  for (int k = 1; k < t; ++k) {
    const std::pair<std::int64_t, std::int64_t> r = range(k);
    pool.emplace_back([&fn, r, k] { fn(r.first, r.second, k); });
  }
  const auto [b0, e0] = range(0);
  fn(b0, e0, 0);
  for (std::thread& th : pool) th.join();
}

template <typename Fn>
void ParallelFor(int threads, std::int64_t n, std::int64_t grain, const Fn& fn) {
  ParallelForIndexed(threads, n, grain, [&fn](std::int64_t b, std::int64_t e, int) { fn(b, e); });
}

// An image in the wide layout of kernels.h; data lives in a Workspace buffer.
struct Image {
  int c{0}, h{0}, w{0};
  std::int64_t rs{0}, ps{0};
  float* data{nullptr};
  float At(int ch, int y, int x) const { return data[ch * ps + y * rs + x]; }
};

enum class Kind { kConv, kAffine, kActivation, kPool, kConcat, kMotion };

// One executable step, after BatchNorm folding and activation fusion.
struct Step {
  Kind kind{Kind::kConv};
  std::string name;
  std::vector<int> in;  // value ids
  int out{0};
  // conv
  int cin{0}, cout{0}, blocks{0};
  int kh{1}, kw{1}, sh{1}, sw{1}, ph{0}, pw{0}, dh{1}, dw{1};
  std::vector<float> weights;  // [cout][cin][kh][kw] until packed
  std::vector<float> bias;     // [cout]
  std::vector<float> packed;
  std::vector<float> packed_bias;
  kernels::Epilogue epilogue{kernels::Epilogue::kNone};
  // activation / affine / pool
  Op op{Op::kRelu};
  float alpha{0.0f};
  std::vector<float> scale, shift;
  bool max_pool{true};
  // FFT path (large stride-1 kernels): per-bin weight matrices, see FftConv.
  bool fft{false};
  std::vector<float> fft_weights;
};

struct Section {
  std::vector<Step> steps;
  int num_values{0};
  std::vector<int> channels;  // per value
};

}  // namespace

struct Workspace::Impl {
  std::vector<std::vector<float>> buffers;
  std::vector<Image> images;
  std::vector<std::int64_t> taps;
  std::vector<float> scratch, scratch2;
  std::vector<float> fa, fb, fc;  // FFT convolution stages
  std::vector<std::vector<float>> fft_pack;
  std::vector<Impl> threads;  // per-thread spaces of a multi-threaded edge query

  float* Buffer(int id, std::int64_t floats) {
    if (static_cast<int>(buffers.size()) <= id) buffers.resize(id + 1);
    if (static_cast<std::int64_t>(buffers[id].size()) < floats) buffers[id].assign(floats, 0.0f);
    return buffers[id].data();
  }
};

Workspace::Workspace() : impl_(std::make_unique<Impl>()) {}
Workspace::~Workspace() = default;
Workspace::Workspace(Workspace&&) noexcept = default;
Workspace& Workspace::operator=(Workspace&&) noexcept = default;

struct CostModel::Impl {
  ModelInfo info;
  Section map;
  int map_input{0}, map_output{0};
  Section head;
  int head_feature{-1}, head_edges{-1};
  int out_time{0}, out_energy{0}, out_risk{0};
  bool risk_is_success{false};
  int rf{1}, stride{1}, offset{0};
};

namespace {

// ---- Building ---------------------------------------------------------------

// Bound on a map-pass value's receptive field, feature stride and |offset|,
// in cells: 2^16 cells is 2.6 km at 4 cm, far past any map the planner uses
// (8 m = 200 cells), and keeps every product below in int64 and the results in
// int. Checked after every layer, so a hostile stack (four pools of stride
// 255: 255^4 > 2^31) is an error naming the layer, not an overflow.
constexpr std::int64_t kMaxWindow = std::int64_t{1} << 16;

struct Geometry {  // of a map-pass value: window of output index u = [offset + stride*u, +rf)
  std::int64_t stride{1}, rf{1}, offset{0};
};

class Builder {
 public:
  Builder(const SafetensorsFile& file, const std::string& what) : file_(file), what_(what) {}

  const StoredTensor& Tensor(const std::string& node, const std::string& param,
                             const std::vector<std::int64_t>& shape) {
    const std::string name = node + "." + param;
    const auto it = file_.tensors.find(name);
    if (it == file_.tensors.end())
      STRIDE_THROW_INPUT(what_ << ": missing tensor '" << name << "' (needed by node '" << node
                               << "')");
    if (it->second.shape != shape) {
      std::ostringstream want, got;
      for (auto d : shape) want << (want.tellp() ? "," : "") << d;
      for (auto d : it->second.shape) got << (got.tellp() ? "," : "") << d;
      STRIDE_THROW_INPUT(what_ << ": tensor '" << name << "' must have shape [" << want.str()
                               << "], got [" << got.str() << "]");
    }
    const std::string& dtype = it->second.dtype;
    if (!IsFloatDtype(dtype))
      STRIDE_THROW_INPUT(what_ << ": tensor '" << name << "' has dtype " << dtype
                               << ", expected a float dtype (F32, F16, BF16 or F64)");
    for (float v : it->second.values)
      if (!std::isfinite(v))
        STRIDE_THROW_INPUT(what_ << ": tensor '" << name << "' holds a non-finite value");
    used_.insert(name);
    return it->second;
  }

  // Compiles one section; `values` maps graph names to value ids (inputs preset).
  // `outputs` are the section's graph outputs: each counts as a reader of its
  // value, so no activation or BatchNorm is fused into a value the caller reads.
  void Compile(const std::vector<arch::Node>& nodes, Section& s, std::map<std::string, int>& values,
               std::map<int, Geometry>* geometry, const std::string& section,
               const std::vector<std::string>& outputs) {
    // Readers per name (node inputs and graph outputs), and per value id the
    // readers of every name that aliases it (dropout and fusion alias names).
    std::map<std::string, int> consumers;
    for (const arch::Node& n : nodes)
      for (const std::string& in : n.inputs) ++consumers[in];
    for (const std::string& out : outputs) ++consumers[out];
    std::map<int, int> readers;
    for (const auto& [name, id] : values) readers[id] += consumers[name];
    std::set<std::string> names;
    for (const auto& [name, id] : values) names.insert(name);
    std::map<int, int> producer;  // value id -> step index
    for (const arch::Node& n : nodes) {
      const std::string where = what_ + ": " + section + " node '" + n.name + "'";
      if (!names.insert(n.name).second) STRIDE_THROW_INPUT(where << ": duplicate node name");
      std::vector<int> in;
      for (const std::string& name : n.inputs) {
        const auto it = values.find(name);
        if (it == values.end())
          STRIDE_THROW_INPUT(where << ": input '" << name
                                   << "' is not a graph input or an earlier node");
        in.push_back(it->second);
      }
      const int c_in = s.channels[in[0]];
      auto new_value = [&](int channels) {
        s.channels.push_back(channels);
        return s.num_values++;
      };
      auto fusable = [&](Kind kind) -> Step* {
        // The producer of in[0] if it is a step of `kind` read by this node alone.
        const auto p = producer.find(in[0]);
        if (p == producer.end() || readers[in[0]] != 1) return nullptr;
        Step& st = s.steps[p->second];
        return st.kind == kind ? &st : nullptr;
      };
      Step step;
      step.name = n.name;
      step.in = in;
      switch (n.op) {
        case Op::kConv2d:
        case Op::kLinear: {
          const bool conv = n.op == Op::kConv2d;
          if (c_in != n.in_channels)
            STRIDE_THROW_INPUT(where << ": expects " << n.in_channels
                                     << " input channels, its input '" << n.inputs[0] << "' has "
                                     << c_in);
          if (!conv && geometry != nullptr)
            STRIDE_THROW_INPUT(
                where << ": 'linear' is an edge-head layer; use a 1x1 conv2d in the map pass");
          step.kind = Kind::kConv;
          step.cin = n.in_channels;
          step.cout = n.out_channels;
          step.blocks = static_cast<int>(RoundUp(step.cout, kBlock) / kBlock);
          if (conv) {
            step.kh = n.kernel[0], step.kw = n.kernel[1];
            step.sh = n.stride[0], step.sw = n.stride[1];
            step.ph = n.padding[0], step.pw = n.padding[1];
            step.dh = n.dilation[0], step.dw = n.dilation[1];
            if (geometry == nullptr && (step.kh != 1 || step.kw != 1 || step.ph || step.pw))
              STRIDE_THROW_INPUT(where << ": edge-head convolutions must be 1x1 without padding");
          }
          std::vector<std::int64_t> shape{step.cout, step.cin};
          if (conv) shape.insert(shape.end(), {step.kh, step.kw});
          step.weights = Tensor(n.name, "weight", shape).values;
          step.bias.assign(step.cout, 0.0f);
          if (n.bias) step.bias = Tensor(n.name, "bias", {step.cout}).values;
          if (n.zero_sum) CheckZeroSum(step, where);
          step.out = new_value(step.cout);
          if (geometry != nullptr) {
            const Geometry g = (*geometry)[in[0]];
            const int span = (step.kh - 1) * step.dh + 1;
            if (step.kh != step.kw || step.sh != step.sw || step.ph != step.pw ||
                step.dh != step.dw)
              STRIDE_THROW_INPUT(where << ": map-pass layers must be square (same rows and cols)");
            (*geometry)[step.out] = CheckedGeometry(
                {g.stride * step.sh, g.rf + (span - 1) * g.stride, g.offset - step.ph * g.stride},
                where);
          }
          break;
        }
        case Op::kBatchNorm: {
          if (c_in != n.out_channels)
            STRIDE_THROW_INPUT(where << ": has " << n.out_channels << " channels, its input '"
                                     << n.inputs[0] << "' has " << c_in);
          const auto& g = Tensor(n.name, "weight", {n.out_channels}).values;
          const auto& b = Tensor(n.name, "bias", {n.out_channels}).values;
          const auto& m = Tensor(n.name, "running_mean", {n.out_channels}).values;
          const auto& v = Tensor(n.name, "running_var", {n.out_channels}).values;
          std::vector<float> scale(n.out_channels), shift(n.out_channels);
          for (int c = 0; c < n.out_channels; ++c) {
            if (!(v[c] >= 0.0f))
              STRIDE_THROW_INPUT(where << ": running_var[" << c << "] must be >= 0, got " << v[c]);
            const double k = g[c] / std::sqrt(static_cast<double>(v[c]) + n.eps);
            const double sh = b[c] - m[c] * k;
            // A tiny running_var + eps gives a huge scale: refused unless it
            // and the shift are finite floats (narrowing a larger double is UB).
            constexpr double kMaxFloat = std::numeric_limits<float>::max();
            if (!(std::abs(k) <= kMaxFloat) || !(std::abs(sh) <= kMaxFloat))
              STRIDE_THROW_INPUT(where << ": folded BatchNorm of channel " << c
                                       << " is not finite (weight / sqrt(running_var + eps) = " << k
                                       << ", shift " << sh << ")");
            scale[c] = static_cast<float>(k);
            shift[c] = static_cast<float>(sh);
          }
          if (Step* p = fusable(Kind::kConv);
              p != nullptr && p->epilogue == kernels::Epilogue::kNone) {
            // Fold into the preceding convolution: w' = k w, b' = k b + shift.
            const std::int64_t per = static_cast<std::int64_t>(p->weights.size()) / p->cout;
            for (int c = 0; c < p->cout; ++c) {
              for (std::int64_t i = 0; i < per; ++i) p->weights[c * per + i] *= scale[c];
              p->bias[c] = p->bias[c] * scale[c] + shift[c];
              bool finite = std::isfinite(p->bias[c]);
              for (std::int64_t i = 0; i < per; ++i)
                finite = finite && std::isfinite(p->weights[c * per + i]);
              if (!finite)
                STRIDE_THROW_INPUT(where << ": folding it into '" << p->name
                                         << "' gives non-finite weights or bias in channel " << c);
            }
            values[n.name] = p->out;
            readers[p->out] = consumers[n.name];
            continue;
          }
          step.kind = Kind::kAffine;
          step.scale = scale;
          step.shift = shift;
          step.out = new_value(c_in);
          if (geometry) (*geometry)[step.out] = (*geometry)[in[0]];
          break;
        }
        case Op::kDropout:
          values[n.name] = in[0];  // identity at inference
          readers[in[0]] += consumers[n.name] - 1;
          continue;
        case Op::kRelu:
        case Op::kLeakyRelu:
          if (Step* p = fusable(Kind::kConv);
              p != nullptr && p->epilogue == kernels::Epilogue::kNone) {
            p->epilogue =
                n.op == Op::kRelu ? kernels::Epilogue::kRelu : kernels::Epilogue::kLeakyRelu;
            p->alpha = n.alpha;
            values[n.name] = p->out;
            readers[p->out] = consumers[n.name];
            continue;
          }
          [[fallthrough]];
        case Op::kElu:
        case Op::kSigmoid:
        case Op::kSoftplus:
        case Op::kTanh:
          step.kind = Kind::kActivation;
          step.op = n.op;
          step.alpha = n.alpha;
          step.out = new_value(c_in);
          if (geometry) (*geometry)[step.out] = (*geometry)[in[0]];
          break;
        case Op::kMaxPool2d:
        case Op::kAvgPool2d: {
          if (geometry == nullptr) STRIDE_THROW_INPUT(where << ": pooling belongs in the map pass");
          step.kind = Kind::kPool;
          step.max_pool = n.op == Op::kMaxPool2d;
          step.kh = n.kernel[0], step.kw = n.kernel[1], step.sh = n.stride[0],
          step.sw = n.stride[1];
          if (step.kh != step.kw || step.sh != step.sw)
            STRIDE_THROW_INPUT(where << ": map-pass layers must be square (same rows and cols)");
          step.out = new_value(c_in);
          const Geometry g = (*geometry)[in[0]];
          (*geometry)[step.out] = CheckedGeometry(
              {g.stride * step.sh, g.rf + (step.kh - 1) * g.stride, g.offset}, where);
          break;
        }
        case Op::kConcat: {
          step.kind = Kind::kConcat;
          int total = 0;
          for (int v : in) total += s.channels[v];
          step.out = new_value(total);
          if (geometry) {
            const Geometry g = (*geometry)[in[0]];
            for (int v : in) {
              const Geometry o = (*geometry)[v];
              if (o.stride != g.stride || o.rf != g.rf || o.offset != g.offset)
                STRIDE_THROW_INPUT(where << ": inputs have different strides or receptive fields");
            }
            (*geometry)[step.out] = g;
          }
          break;
        }
        case Op::kMotionFeatures:
          if (geometry != nullptr || n.inputs[0] != "edges")
            STRIDE_THROW_INPUT(where
                               << ": motion_features belongs in the edge head and reads 'edges'");
          step.kind = Kind::kMotion;
          step.out = new_value(10);
          break;
      }
      if (n.op != Op::kMotionFeatures)
        for (const std::string& name : n.inputs)
          if (name == "edges")
            STRIDE_THROW_INPUT(where << ": 'edges' may only be read by motion_features");
      values[n.name] = step.out;
      readers[step.out] = consumers[n.name];
      producer[step.out] = static_cast<int>(s.steps.size());
      s.steps.push_back(std::move(step));
    }
  }

  void CheckUnused() const {
    for (const auto& [name, tensor] : file_.tensors) {
      (void)tensor;
      if (name.rfind(kCheckPrefix, 0) == 0) continue;
      // PyTorch's BatchNorm step counter: meaningless at inference.
      const std::string counter = ".num_batches_tracked";
      if (name.size() > counter.size() &&
          name.compare(name.size() - counter.size(), counter.size(), counter) == 0 &&
          used_.count(name.substr(0, name.size() - counter.size()) + ".running_mean"))
        continue;
      if (!used_.count(name))
        STRIDE_THROW_INPUT(what_ << ": tensor '" << name
                                 << "' is not used by any node of stride.arch");
    }
  }

 private:
  static Geometry CheckedGeometry(const Geometry& g, const std::string& where) {
    if (g.rf > kMaxWindow || g.stride > kMaxWindow || g.offset < -kMaxWindow ||
        g.offset > kMaxWindow)
      STRIDE_THROW_INPUT(where << ": receptive field " << g.rf << ", stride " << g.stride
                               << " or offset " << g.offset << " exceeds " << kMaxWindow
                               << " cells");
    return g;
  }

  void CheckZeroSum(const Step& step, const std::string& where) const {
    const int per = step.kh * step.kw;
    for (int k = 0; k < step.cout * step.cin; ++k) {
      double sum = 0.0, mag = 0.0;
      for (int t = 0; t < per; ++t)
        sum += step.weights[k * per + t], mag += std::abs(step.weights[k * per + t]);
      if (std::abs(sum) > 1e-5 * mag + 1e-7)
        STRIDE_THROW_INPUT(where << ": declared zero_sum but kernel (" << k / step.cin << ", "
                                 << k % step.cin << ") sums to " << sum);
    }
  }

  const SafetensorsFile& file_;
  std::string what_;
  std::set<std::string> used_;
};

// ---- FFT convolution ---------------------------------------------------------
//
// A large stride-1 kernel (ArtPlanner's 15 x 15 layer, 82% of its FLOPs) runs
// as overlap-save FFT convolution on 32 x 32 tiles (18 x 18 outputs per tile
// for k = 15): ~9x fewer operations than the direct form. Every stage is a
// matrix product done by the same vector kernel as the convolutions:
//   A  row DFT (32 real -> 17 complex) of every tile row,
//   B  column DFT (32-point complex) -> spectra X[bin][ci][tile],
//   C  per bin: Y[tile][co] = sum_ci conj(W[co][ci]) X[ci][tile] (a real
//      128 x 128 matrix per bin, precomputed at load),
//   D  inverse column DFT (only the 18 valid rows),
//   E  inverse real row DFT (only the 18 valid columns), then bias,
//      activation and scatter into the output.

constexpr int kFftN = 32;                 // tile side
constexpr int kFftBinsJ = kFftN / 2 + 1;  // 17 column bins (real input)
constexpr int kFftBins = kFftN * kFftBinsJ;
constexpr double kTwoPi = 6.283185307179586476925286766559;

bool UseFft(const Step& st, bool allowed) {
  return allowed && st.kind == Kind::kConv && st.kh == st.kw && st.kh >= 9 && st.kh <= kFftN - 8 &&
         st.sh == 1 && st.sw == 1 && st.dh == 1 && st.dw == 1 && st.ph == 0 && st.pw == 0 &&
         st.cin % 4 == 0;
}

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
  int t{0};                                 // valid outputs per tile side
  std::vector<float> row, col, icol, irow;  // packed
  int row_blocks, col_blocks, icol_blocks, irow_blocks;
};

// DFT matrices for output tile side t (depends on the kernel size only).
const DftMatrices& Dft(int t) {
  static std::mutex mutex;
  static std::map<int, std::unique_ptr<DftMatrices>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto& slot = cache[t];
  if (slot) return *slot;
  auto d = std::make_unique<DftMatrices>();
  d->t = t;
  const int n = kFftN;
  std::vector<double> row(2 * kFftBinsJ * n), col(2 * n * 2 * n), icol(2 * t * 2 * n),
      irow(t * 2 * kFftBinsJ);
  for (int j = 0; j < kFftBinsJ; ++j)
    for (int c = 0; c < n; ++c) {
      row[(2 * j) * n + c] = std::cos(kTwoPi * j * c / n);
      row[(2 * j + 1) * n + c] = -std::sin(kTwoPi * j * c / n);
    }
  // Forward complex DFT on [re(32); im(32)]: multiply by exp(-i theta).
  for (int k = 0; k < n; ++k)
    for (int r = 0; r < n; ++r) {
      const double c = std::cos(kTwoPi * k * r / n), s = std::sin(kTwoPi * k * r / n);
      col[k * 2 * n + r] = c;
      col[k * 2 * n + n + r] = s;
      col[(n + k) * 2 * n + r] = -s;
      col[(n + k) * 2 * n + n + r] = c;
    }
  // Inverse on [re; im] over k, rows r < t only: multiply by exp(+i theta).
  for (int r = 0; r < t; ++r)
    for (int k = 0; k < n; ++k) {
      const double c = std::cos(kTwoPi * k * r / n), s = std::sin(kTwoPi * k * r / n);
      icol[r * 2 * n + k] = c;
      icol[r * 2 * n + n + k] = -s;
      icol[(t + r) * 2 * n + k] = s;
      icol[(t + r) * 2 * n + n + k] = c;
    }
  // Inverse real row DFT from the 17 Hermitian bins, columns c < t, with 1/N^2.
  for (int c = 0; c < t; ++c)
    for (int j = 0; j < kFftBinsJ; ++j) {
      const double w = (j == 0 || j == n / 2 ? 1.0 : 2.0) / (double(n) * n);
      irow[c * 2 * kFftBinsJ + 2 * j] = w * std::cos(kTwoPi * j * c / n);
      irow[c * 2 * kFftBinsJ + 2 * j + 1] = -w * std::sin(kTwoPi * j * c / n);
    }
  d->row = PackMatrix(row, 2 * kFftBinsJ, n);
  d->col = PackMatrix(col, 2 * n, 2 * n);
  d->icol = PackMatrix(icol, 2 * t, 2 * n);
  d->irow = PackMatrix(irow, t, 2 * kFftBinsJ);
  d->row_blocks = static_cast<int>(RoundUp(2 * kFftBinsJ, kBlock) / kBlock);
  d->col_blocks = 2 * n / kBlock;
  d->icol_blocks = static_cast<int>(RoundUp(2 * t, kBlock) / kBlock);
  d->irow_blocks = static_cast<int>(RoundUp(t, kBlock) / kBlock);
  slot = std::move(d);
  return *slot;
}

// Plane stride of the per-bin product's B operand and output ([2*cin] x [2*cout]).
// The weights' planes are packed tightly (reads past a plane's end land in the
// next plane or the bin's slack and only feed ignored outputs); the outputs'
// planes have room for a whole last pixel block.
std::int64_t FftWeightStride(const Step& st) { return RoundUp(2 * st.cout, 16); }
std::int64_t FftWeightBin(const Step& st) { return 2 * st.cin * FftWeightStride(st) + 64; }
std::int64_t FftProductStride(const Step& st) { return RoundUp(2 * st.cout + 64, 16); }

// Per-bin real matrices [bin][k = (part, ci)][p = (part, co)] of conj(W).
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
          // Y = conj(W) X: re = Wr Xr + Wi Xi, im = Wr Xi - Wi Xr.
          m[ci * ps + co] = wr;
          m[ci * ps + cout + co] = -wi;
          m[(cin + ci) * ps + co] = wi;
          m[(cin + ci) * ps + cout + co] = wr;
        }
    }
}

// C[rows][P] = A (packed, `blocks`) x B[K][P]; planes of B and C at the given strides.
void Gemm(const kernels::KernelTable& kt, const float* packed, int blocks, int K, const float* b,
          std::int64_t bs, float* c, std::int64_t cs, std::int64_t P, int threads) {
  static const std::int64_t kTap0[1] = {0};
  static const std::vector<float> kZeros(64 * kBlock, 0.0f);
  kernels::ConvArgs a;
  a.in = b, a.in_plane = bs, a.in_channels = K, a.taps = kTap0, a.num_taps = 1;
  a.weights = packed, a.bias = kZeros.data(), a.blocks = blocks, a.out = c, a.out_plane = cs;
  ParallelFor(threads, P, kt.pixel_block,
              [&](std::int64_t p0, std::int64_t p1) { kt.conv(a, p0, p1); });
}

float* Scratch(std::vector<float>& v, std::int64_t floats) {
  if (static_cast<std::int64_t>(v.size()) < floats) v.assign(floats, 0.0f);
  return v.data();
}

void Pack(Step& st, bool fft) {
  if (st.kind != Kind::kConv) return;
  if (UseFft(st, fft)) {
    st.fft = true;
    PrepareFft(st);
  }
  const int taps = st.kh * st.kw;
  st.packed.assign(static_cast<std::size_t>(st.blocks) * st.cin * taps * kBlock, 0.0f);
  st.packed_bias.assign(static_cast<std::size_t>(st.blocks) * kBlock, 0.0f);
  for (int co = 0; co < st.cout; ++co) {
    const int b = co / kBlock, lane = co % kBlock;
    st.packed_bias[co] = st.bias[co];
    for (int ci = 0; ci < st.cin; ++ci)
      for (int t = 0; t < taps; ++t)
        st.packed[((static_cast<std::size_t>(b) * st.cin + ci) * taps + t) * kBlock + lane] =
            st.weights[(static_cast<std::size_t>(co) * st.cin + ci) * taps + t];
  }
  st.weights.clear();
  st.weights.shrink_to_fit();
}

// ---- Work and memory, before running ------------------------------------------
//
// A file chooses its graph and its self-check input, so both are priced before
// anything runs: FLOPs as the direct kernels count them (the FFT path does
// fewer) and the workspace bytes the run allocates (value buffers, which a
// Workspace keeps, plus the largest scratch). Doubles: no overflow whatever
// the shapes.

struct Shape {
  double c{0}, h{0}, w{0}, rs{0};
};

struct Cost {
  double flops{0.0};
  double bytes{0.0};
  std::string too_small;  ///< the first step whose output would be empty, if any
};

double Buffer(double c, double npix) {
  return 4.0 * (RoundUp(static_cast<std::int64_t>(c), kBlock) * (npix + kSlack + 16) + kSlack);
}

// Caps on what a weights file may ask for, priced by Estimate. ArtPlanner,
// the heaviest default net, needs 15 GFLOP (direct count) and 0.05 GB of
// workspace per map pass on the planner's 8 m x 8 m map (200 x 200 cells at
// 4 cm), 123 GFLOP and 0.34 GB on a 512 x 512 map (20 m), 25 kFLOP per edge in
// the head, and ~1 GFLOP for its own self-check. The caps sit far above that,
// priced on the 512 x 512 reference map (larger than any map the planner
// uses), so any sensible net loads while a hostile file cannot make a load or
// a planning query take minutes or exhaust memory:
//  - map pass on the reference map: kMaxMapPassFlops (~33x ArtPlanner's) and
//    kMaxMapPassBytes (~24x);
//  - edge head: kMaxHeadFlopsPerEdge (~40x);
//  - the load-time self-check (a map and edges of the file's choosing):
//    kMaxCheckFlops in all (~3 ArtPlanner map passes on the planner's map,
//    ~40x its own check) and kMaxMapPassBytes, checked before it runs.
constexpr int kReferenceCells = 512;
constexpr double kMaxMapPassFlops = 4e12;
constexpr double kMaxMapPassBytes = 8e9;
constexpr double kMaxHeadFlopsPerEdge = 1e6;
constexpr double kMaxCheckFlops = 5e10;

// The cost of running section `s` with its input values shaped as `inputs`.
Cost Estimate(const Section& s, std::vector<Shape> shapes) {
  Cost cost;
  shapes.resize(s.num_values);
  double scratch = 0.0;
  for (const Shape& in : shapes)
    if (in.c > 0) cost.bytes += Buffer(in.c, (in.h - 1) * in.rs + in.w);
  for (const Step& st : s.steps) {
    const Shape in = shapes[st.in[0]];
    Shape out;
    double step_scratch = 0.0;
    switch (st.kind) {
      case Kind::kConv: {
        const double hp = in.h + 2 * st.ph, wp = in.w + 2 * st.pw;
        const double rs = st.ph > 0 || st.pw > 0 ? wp : in.rs;
        if (st.ph > 0 || st.pw > 0) step_scratch += 4.0 * st.cin * (hp * wp + kSlack + 16);
        const double oh = hp - (st.kh - 1.0) * st.dh, ow = wp - (st.kw - 1.0) * st.dw;
        if (oh < 1 || ow < 1) {
          cost.too_small = st.name;
          return cost;
        }
        const double npix = (oh - 1) * rs + ow;
        cost.flops += 2.0 * st.cin * RoundUp(st.cout, kBlock) * st.kh * st.kw * npix;
        out = {static_cast<double>(st.cout), oh, ow, rs};
        if (st.sh > 1 || st.sw > 1) {
          step_scratch += Buffer(st.cout, npix);
          out.h = std::floor((oh - 1) / st.sh) + 1, out.w = std::floor((ow - 1) / st.sw) + 1;
          out.rs = out.w;
        }
        if (st.fft) {  // the stages' scratch (fa, fb, fc of RunFftConv)
          const double t = kFftN - st.kh + 1;
          const double tiles = std::ceil(oh / t) * std::ceil(ow / t);
          const double stage =
              std::max({kFftN * st.cin * tiles * kFftN,
                        2.0 * kFftN * kFftBinsJ * std::max(st.cin, st.cout) * tiles,
                        2.0 * kFftBinsJ * st.cout * tiles * t});
          step_scratch += 4.0 * (2 * (stage + 64 * 2 * kFftN) +
                                 kFftBins * (tiles + kBlock) * (2.0 * st.cout + 80));
        }
        break;
      }
      case Kind::kPool:
        if (in.h < st.kh || in.w < st.kw) {
          cost.too_small = st.name;
          return cost;
        }
        out = {in.c, std::floor((in.h - st.kh) / st.sh) + 1, std::floor((in.w - st.kw) / st.sw) + 1,
               0};
        out.rs = out.w;
        cost.flops += out.c * out.h * out.w * st.kh * st.kw;
        break;
      case Kind::kAffine:
      case Kind::kActivation:
        out = in;
        cost.flops += (st.kind == Kind::kAffine ? 2.0 : 20.0) * in.c * ((in.h - 1) * in.rs + in.w);
        break;
      case Kind::kConcat:
        out = {0, in.h, in.w, in.w};
        for (int v : st.in) {
          if (shapes[v].h != in.h || shapes[v].w != in.w) {
            cost.too_small = st.name;
            return cost;
          }
          out.c += shapes[v].c;
        }
        cost.flops += out.c * out.h * out.w;
        break;
      case Kind::kMotion:
        out = {10, 1, in.w, in.w};
        cost.flops += 40.0 * in.w;
        break;
    }
    shapes[st.out] = out;
    cost.bytes += Buffer(out.c, (out.h - 1) * out.rs + out.w);
    scratch = std::max(scratch, step_scratch);
  }
  cost.bytes += scratch;
  return cost;
}

Cost MapPassCost(const CostModel::Impl& m, double rows, double cols) {
  return Estimate(m.map, {{1, rows, cols, cols}});
}

Cost HeadCost(const CostModel::Impl& m, double edges) {
  return Estimate(m.head, {{static_cast<double>(m.info.feature_channels), 1, edges, edges},
                           {0, 1, edges, edges}});
}

void CheckWorkCaps(const CostModel::Impl& m, const std::string& what) {
  const double side = std::max(kReferenceCells, m.rf);
  const Cost map = MapPassCost(m, side, side);
  if (!map.too_small.empty())
    STRIDE_THROW_INPUT(what << ": map_pass node '" << map.too_small << "' has an empty output on a "
                            << side << " x " << side << " map");
  if (map.flops > kMaxMapPassFlops || map.bytes > kMaxMapPassBytes)
    STRIDE_THROW_INPUT(what << ": stride.arch asks for " << map.flops / 1e9 << " GFLOP and "
                            << map.bytes / 1e9 << " GB per map pass on a " << side << " x " << side
                            << " map; the caps are " << kMaxMapPassFlops / 1e9 << " GFLOP and "
                            << kMaxMapPassBytes / 1e9 << " GB");
  const Cost head = HeadCost(m, 1024);
  if (head.flops / 1024 > kMaxHeadFlopsPerEdge)
    STRIDE_THROW_INPUT(what << ": stride.arch's edge_head asks for " << head.flops / 1024 / 1e6
                            << " MFLOP per edge; the cap is " << kMaxHeadFlopsPerEdge / 1e6);
}

void CheckCheckCaps(const CostModel::Impl& m, double rows, double cols, double edges,
                    const std::string& what) {
  if (rows < m.rf || cols < m.rf)
    STRIDE_THROW_INPUT(what << ": reference tensor 'stride.check.map' (" << rows << " x " << cols
                            << ") is smaller than the receptive field (" << m.rf << ")");
  const Cost map = MapPassCost(m, rows, cols);
  if (!map.too_small.empty())
    STRIDE_THROW_INPUT(what << ": reference tensor 'stride.check.map' is too small: node '"
                            << map.too_small << "' has an empty output");
  const Cost head = HeadCost(m, std::min(edges, 1024.0));
  const double flops = map.flops + head.flops * std::ceil(edges / 1024);
  if (flops > kMaxCheckFlops || map.bytes > kMaxMapPassBytes)
    STRIDE_THROW_INPUT(what << ": the reference check ('stride.check.map' " << rows << " x " << cols
                            << ", 'stride.check.edges' " << edges << ") asks for " << flops / 1e9
                            << " GFLOP and " << map.bytes / 1e9 << " GB; the caps are "
                            << kMaxCheckFlops / 1e9 << " GFLOP and " << kMaxMapPassBytes / 1e9
                            << " GB");
}

nlohmann::json ParseMetaJson(const SafetensorsFile& file, const std::string& key,
                             const std::string& what) {
  const auto it = file.metadata.find(key);
  if (it == file.metadata.end()) STRIDE_THROW_INPUT(what << ": __metadata__ lacks '" << key << "'");
  nlohmann::json j = ParseStrictJson(it->second, what + ": __metadata__ '" + key + "'");
  if (!j.is_object())
    STRIDE_THROW_INPUT(what << ": __metadata__ '" << key << "' must be a JSON object");
  return j;
}

// An integer in [lo, hi]; a fraction (50.7) or a float (50.0) is an error, not 50.
int GetBoundedInt(const nlohmann::json& j, const char* key, const std::string& where,
                  std::int64_t lo, std::int64_t hi) {
  const bool ok = j.contains(key) && j[key].is_number_integer() &&
                  (j[key].is_number_unsigned()
                       ? j[key].get<std::uint64_t>() <= static_cast<std::uint64_t>(hi)
                       : j[key].get<std::int64_t>() >= lo && j[key].get<std::int64_t>() <= hi);
  if (!ok)
    STRIDE_THROW_INPUT(where << ": '" << key << "' must be an integer in [" << lo << ", " << hi
                             << "], got " << (j.contains(key) ? j[key].dump() : "nothing"));
  return static_cast<int>(j[key].get<std::int64_t>());
}

double GetPositive(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number() || !(j[key].get<double>() > 0.0) ||
      !std::isfinite(j[key].get<double>()))
    STRIDE_THROW_INPUT(where << ": '" << key << "' must be a finite number > 0");
  return j[key].get<double>();
}

// ---- Running ----------------------------------------------------------------

Image Allocate(Workspace::Impl& ws, int id, int c, int h, int w, std::int64_t rs,
               std::int64_t npix) {
  Image im;
  im.c = c, im.h = h, im.w = w, im.rs = rs;
  im.ps = RoundUp(npix + kSlack, 16);
  im.data = ws.Buffer(id, RoundUp(c, kBlock) * im.ps + kSlack);
  return im;
}

void RunConv(const Step& st, const Image& src_in, Image& out, Workspace::Impl& ws, int id,
             const kernels::KernelTable& k, int threads) {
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
  const bool strided = st.sh > 1 || st.sw > 1;
  Image full;
  if (strided) {
    full.c = st.cout, full.h = oh, full.w = ow, full.rs = src.rs,
    full.ps = RoundUp(npix + kSlack, 16);
    const std::int64_t need = RoundUp(st.cout, kBlock) * full.ps + kSlack;
    if (static_cast<std::int64_t>(ws.scratch2.size()) < need) ws.scratch2.assign(need, 0.0f);
    full.data = ws.scratch2.data();
  } else {
    out = Allocate(ws, id, st.cout, oh, ow, src.rs, npix);
    full = out;
  }
  kernels::ConvArgs a;
  a.in = src.data, a.in_plane = src.ps, a.in_channels = st.cin;
  a.taps = ws.taps.data(), a.num_taps = static_cast<int>(ws.taps.size());
  a.weights = st.packed.data(), a.bias = st.packed_bias.data(), a.blocks = st.blocks;
  a.out = full.data, a.out_plane = full.ps, a.epilogue = st.epilogue, a.slope = st.alpha;
  ParallelFor(threads, npix, k.pixel_block,
              [&](std::int64_t b, std::int64_t e) { k.conv(a, b, e); });
  if (strided) {
    const int sh = (oh - 1) / st.sh + 1, sw = (ow - 1) / st.sw + 1;
    out = Allocate(ws, id, st.cout, sh, sw, sw, static_cast<std::int64_t>(sh) * sw);
    for (int c = 0; c < st.cout; ++c)
      for (int y = 0; y < sh; ++y)
        for (int x = 0; x < sw; ++x)
          out.data[c * out.ps + y * out.rs + x] = full.At(c, y * st.sh, x * st.sw);
  }
}

void RunFftConv(const Step& st, const Image& x, Image& out, Workspace::Impl& ws, int id,
                const kernels::KernelTable& kt, int threads) {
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
  // A: tile rows -> row spectra. Input planes: column c; P = (ci, tile, r).
  const std::int64_t pa = static_cast<std::int64_t>(cin) * tiles * n, sa = RoundUp(pa + 64, 16);
  float* a_in = Scratch(ws.fa, n * sa + kSlack);
  ParallelFor(threads, cin, 1, [&](std::int64_t lo_, std::int64_t hi_) {
    for (int ci = static_cast<int>(lo_); ci < hi_; ++ci)
      for (int ty = 0; ty < nty; ++ty)
        for (int tx = 0; tx < ntx; ++tx) {
          const std::int64_t base = (static_cast<std::int64_t>(ci) * tiles + ty * ntx + tx) * n;
          for (int r = 0; r < n; ++r) {
            const int row = ty * t + r;
            const float* src = x.data + ci * x.ps + static_cast<std::int64_t>(row) * x.rs + tx * t;
            const int valid = row < x.h ? std::clamp(x.w - tx * t, 0, n) : 0;
            for (int c = 0; c < valid; ++c) a_in[c * sa + base + r] = src[c];
            for (int c = valid; c < n; ++c) a_in[c * sa + base + r] = 0.0f;
          }
        }
  });
  lap("gather");
  float* a_out = Scratch(ws.fb, d.row_blocks * kBlock * sa + kSlack);
  Gemm(kt, d.row.data(), d.row_blocks, n, a_in, sa, a_out, sa, pa, threads);
  lap("row dft");
  // B: column DFT. Planes (part, r); P = (j, ci, tile).
  const std::int64_t pb = static_cast<std::int64_t>(kFftBinsJ) * cin * tiles,
                     sb = RoundUp(pb + 64, 16);
  float* b_in = Scratch(ws.fa, 2 * n * sb + kSlack);
  ParallelFor(threads, kFftBinsJ, 1, [&](std::int64_t lo_, std::int64_t hi_) {
    for (int j = static_cast<int>(lo_); j < hi_; ++j)
      for (int part = 0; part < 2; ++part) {
        const float* src = a_out + (2 * j + part) * sa;
        for (int ci = 0; ci < cin; ++ci)
          for (int tile = 0; tile < tiles; ++tile) {
            const float* s = src + (static_cast<std::int64_t>(ci) * tiles + tile) * n;
            const std::int64_t dst = (static_cast<std::int64_t>(j) * cin + ci) * tiles + tile;
            for (int r = 0; r < n; ++r) b_in[(part * n + r) * sb + dst] = s[r];
          }
      }
  });
  lap("relayout B");
  float* b_out = Scratch(ws.fb, 2 * n * sb + kSlack);
  Gemm(kt, d.col.data(), d.col_blocks, 2 * n, b_in, sb, b_out, sb, pb, threads);
  lap("col dft");
  // C: per bin, [tile] x [(part, ci)] times conj(W) [(part, ci)] x [(part, co)].
  const int tile_blocks = static_cast<int>(RoundUp(tiles, kBlock) / kBlock);
  const std::int64_t ps = FftProductStride(st), ybin = tile_blocks * kBlock * ps;
  const std::int64_t wps = FftWeightStride(st), wbin = FftWeightBin(st);
  float* yhat = Scratch(ws.fc, kFftBins * ybin + kSlack);
  const int kdim = 2 * cin;
  ws.fft_pack.resize(threads);
  for (auto& v : ws.fft_pack) Scratch(v, static_cast<std::int64_t>(tile_blocks) * kdim * kBlock);
  static const std::int64_t kTap0[1] = {0};
  static const std::vector<float> kZeros(64 * kBlock, 0.0f);
  ParallelForIndexed(threads, kFftBins, 1, [&](std::int64_t f0, std::int64_t f1, int slot) {
    float* packed = ws.fft_pack[slot].data();
    for (std::int64_t f = f0; f < f1; ++f) {
      const int kr = static_cast<int>(f / kFftBinsJ), j = static_cast<int>(f % kFftBinsJ);
      for (int part = 0; part < 2; ++part)
        for (int ci = 0; ci < cin; ++ci) {
          const float* src =
              b_out + (part * n + kr) * sb + (static_cast<std::int64_t>(j) * cin + ci) * tiles;
          const int kk = part * cin + ci;
          for (int tile = 0; tile < tiles; ++tile)
            packed[(static_cast<std::int64_t>(tile / kBlock) * kdim + kk) * kBlock +
                   tile % kBlock] = src[tile];
        }
      kernels::ConvArgs a;
      a.in = st.fft_weights.data() + f * wbin, a.in_plane = wps, a.in_channels = kdim,
      a.taps = kTap0, a.num_taps = 1;
      a.weights = packed, a.bias = kZeros.data(), a.blocks = tile_blocks, a.out = yhat + f * ybin,
      a.out_plane = ps;
      kt.conv(a, 0, 2 * cout);
    }
  });
  lap("product");
  // D: inverse column DFT, rows r < t. Planes (part, kr); P = (j, co, tile).
  const std::int64_t pd = static_cast<std::int64_t>(kFftBinsJ) * cout * tiles,
                     sd = RoundUp(pd + 64, 16);
  float* d_in = Scratch(ws.fa, 2 * n * sd + kSlack);
  ParallelFor(threads, n, 1, [&](std::int64_t lo_, std::int64_t hi_) {
    for (int kr = static_cast<int>(lo_); kr < hi_; ++kr)
      for (int j = 0; j < kFftBinsJ; ++j) {
        const float* y = yhat + (kr * kFftBinsJ + j) * ybin;
        for (int tile = 0; tile < tiles; ++tile)
          for (int part = 0; part < 2; ++part) {
            const float* s = y + tile * ps + part * cout;
            float* dst =
                d_in + (part * n + kr) * sd + static_cast<std::int64_t>(j) * cout * tiles + tile;
            for (int co = 0; co < cout; ++co) dst[co * tiles] = s[co];
          }
      }
  });
  lap("relayout D");
  float* d_out = Scratch(ws.fb, d.icol_blocks * kBlock * sd + kSlack);
  Gemm(kt, d.icol.data(), d.icol_blocks, 2 * n, d_in, sd, d_out, sd, pd, threads);
  lap("inv col");
  // E: inverse real row DFT, columns c < t. Planes (j, part); P = (co, tile, r).
  const std::int64_t pe = static_cast<std::int64_t>(cout) * tiles * t, se = RoundUp(pe + 64, 16);
  float* e_in = Scratch(ws.fa, 2 * kFftBinsJ * se + kSlack);
  for (int part = 0; part < 2; ++part)
    for (int r = 0; r < t; ++r)
      for (int j = 0; j < kFftBinsJ; ++j) {
        const float* s = d_out + (part * t + r) * sd + static_cast<std::int64_t>(j) * cout * tiles;
        float* dst = e_in + (2 * j + part) * se + r;
        for (std::int64_t q = 0; q < static_cast<std::int64_t>(cout) * tiles; ++q)
          dst[q * t] = s[q];
      }
  lap("relayout E");
  float* e_out = Scratch(ws.fb, d.irow_blocks * kBlock * se + kSlack);
  Gemm(kt, d.irow.data(), d.irow_blocks, 2 * kFftBinsJ, e_in, se, e_out, se, pe, threads);
  lap("inv row");
  // Scatter the valid outputs, with bias and activation.
  out = Allocate(ws, id, cout, oh, ow, ow, static_cast<std::int64_t>(oh) * ow);
  ParallelFor(threads, cout, 1, [&](std::int64_t lo_, std::int64_t hi_) {
    for (int co = static_cast<int>(lo_); co < hi_; ++co) {
      const float bias = st.packed_bias[co];
      for (int ty = 0; ty < nty; ++ty)
        for (int tx = 0; tx < ntx; ++tx) {
          const std::int64_t q = (static_cast<std::int64_t>(co) * tiles + ty * ntx + tx) * t;
          for (int r = 0; r < t && ty * t + r < oh; ++r) {
            float* dst =
                out.data + co * out.ps + static_cast<std::int64_t>(ty * t + r) * out.rs + tx * t;
            const int cols = std::min(t, ow - tx * t);
            for (int c = 0; c < cols; ++c) {
              float v = e_out[c * se + q + r] + bias;
              if (st.epilogue == kernels::Epilogue::kRelu) v = v > 0.0f ? v : 0.0f;
              if (st.epilogue == kernels::Epilogue::kLeakyRelu) v = v > 0.0f ? v : v * st.alpha;
              dst[c] = v;
            }
          }
        }
    }
  });
  lap("scatter");
}

void RunPool(const Step& st, const Image& in, Image& out, Workspace::Impl& ws, int id,
             int threads) {
  const int oh = (in.h - st.kh) / st.sh + 1, ow = (in.w - st.kw) / st.sw + 1;
  out = Allocate(ws, id, in.c, oh, ow, ow, static_cast<std::int64_t>(oh) * ow);
  const float inv = 1.0f / static_cast<float>(st.kh * st.kw);
  ParallelFor(threads, in.c, 1, [&](std::int64_t c0, std::int64_t c1) {
    for (std::int64_t c = c0; c < c1; ++c) {
      for (int y = 0; y < oh; ++y) {
        float* dst = out.data + c * out.ps + y * out.rs;
        const float* row0 = in.data + c * in.ps + static_cast<std::int64_t>(y) * st.sh * in.rs;
        if (st.max_pool) {
          for (int x = 0; x < ow; ++x) dst[x] = row0[x * st.sw];
          for (int ky = 0; ky < st.kh; ++ky)
            for (int kx = 0; kx < st.kw; ++kx) {
              const float* r = row0 + ky * in.rs + kx;
              for (int x = 0; x < ow; ++x) dst[x] = std::max(dst[x], r[x * st.sw]);
            }
        } else {
          for (int x = 0; x < ow; ++x) dst[x] = 0.0f;
          for (int ky = 0; ky < st.kh; ++ky)
            for (int kx = 0; kx < st.kw; ++kx) {
              const float* r = row0 + ky * in.rs + kx;
              for (int x = 0; x < ow; ++x) dst[x] += r[x * st.sw];
            }
          for (int x = 0; x < ow; ++x) dst[x] *= inv;
        }
      }
    }
  });
}

float Activate(Op op, float x, float alpha) {
  switch (op) {
    case Op::kRelu:
      return x > 0.0f ? x : 0.0f;
    case Op::kLeakyRelu:
      return x > 0.0f ? x : alpha * x;
    case Op::kElu:
      return x > 0.0f ? x : alpha * std::expm1(x);
    case Op::kSigmoid:
      return 1.0f / (1.0f + std::exp(-x));
    case Op::kSoftplus:
      return x > 20.0f ? x : std::log1p(std::exp(x));  // PyTorch's threshold
    case Op::kTanh:
      return std::tanh(x);
    default:
      return x;
  }
}

// Runs one section on prepared input images.
void RunSection(const Section& s, Workspace::Impl& ws, const kernels::KernelTable& k, int threads,
                const float* edges, std::int64_t num_edges, int edges_value) {
  static const bool profile = std::getenv("STRIDE_INFERENCE_PROFILE") != nullptr;
  for (const Step& st : s.steps) {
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
          RunFftConv(st, in, out, ws, st.out, k, threads);
        } else {
          RunConv(st, in, out, ws, st.out, k, threads);
        }
        break;
      case Kind::kPool:
        RunPool(st, in, out, ws, st.out, threads);
        break;
      case Kind::kAffine:
      case Kind::kActivation: {
        const std::int64_t npix = (in.h - 1) * in.rs + in.w;
        out = Allocate(ws, st.out, in.c, in.h, in.w, in.rs, npix);
        for (int c = 0; c < in.c; ++c) {
          const float* src = in.data + c * in.ps;
          float* dst = out.data + c * out.ps;
          if (st.kind == Kind::kAffine) {
            for (std::int64_t p = 0; p < npix; ++p) dst[p] = src[p] * st.scale[c] + st.shift[c];
          } else {
            for (std::int64_t p = 0; p < npix; ++p) dst[p] = Activate(st.op, src[p], st.alpha);
          }
        }
        break;
      }
      case Kind::kConcat: {
        int total = 0;
        for (int v : st.in) total += ws.images[v].c;
        out = Allocate(ws, st.out, total, in.h, in.w, in.w, static_cast<std::int64_t>(in.h) * in.w);
        int c0 = 0;
        for (int v : st.in) {
          const Image& part = ws.images[v];
          if (part.h != in.h || part.w != in.w)
            STRIDE_THROW_INPUT("concat '" << st.name << "': inputs have different sizes");
          for (int c = 0; c < part.c; ++c, ++c0)
            for (int y = 0; y < part.h; ++y)
              std::memcpy(out.data + c0 * out.ps + y * out.rs,
                          part.data + c * part.ps + y * part.rs, sizeof(float) * part.w);
        }
        break;
      }
      case Kind::kMotion: {
        (void)edges_value;
        out = Allocate(ws, st.out, 10, 1, static_cast<int>(num_edges), num_edges, num_edges);
        double f[10];
        for (std::int64_t b = 0; b < num_edges; ++b) {
          MotionFeatures(edges + 6 * b, f);
          for (int c = 0; c < 10; ++c) out.data[c * out.ps + b] = static_cast<float>(f[c]);
        }
        break;
      }
    }
  }
}

}  // namespace

void MotionFeatures(const float edge[6], double out[10]) noexcept {
  const double dx = static_cast<double>(edge[3]) - edge[0];
  const double dy = static_cast<double>(edge[4]) - edge[1];
  const double dyaw = WrapAngle(static_cast<double>(edge[5]) - edge[2]);
  const double yaw = edge[2];
  out[0] = dx;
  out[1] = dy;
  out[2] = std::sqrt(dx * dx + dy * dy);
  out[3] = std::atan2(dy, dx);
  out[4] = dyaw;
  out[5] = std::cos(dyaw);
  out[6] = std::sin(dyaw);
  out[7] = yaw;
  out[8] = std::cos(yaw);
  out[9] = std::sin(yaw);
}

void CostModel::Options::Validate() const {
  if (num_threads < 1 || num_threads > 256)
    STRIDE_THROW_INPUT("CostModel::Options: num_threads must be in [1, 256], got " << num_threads);
  if (!isa.empty() && isa != "generic" && isa != "avx2" && isa != "avx512")
    STRIDE_THROW_INPUT("CostModel::Options: isa must be '', generic, avx2 or avx512, got '" << isa
                                                                                            << "'");
}

CostModel::CostModel(std::shared_ptr<const Impl> impl, Options options)
    : impl_(std::move(impl)), options_(std::move(options)), info_(impl_->info) {
  options_.Validate();
  info_.isa = kernels::SelectKernels(options_.isa).name;
}

const ModelInfo& CostModel::info() const { return info_; }

CostModel CostModel::WithOptions(const Options& options) const { return CostModel(impl_, options); }

CostModel CostModel::Load(const std::string& path, const Options& options) {
  options.Validate();
  return FromFile(ReadSafetensors(path), path, options);
}

CostModel CostModel::FromFile(const SafetensorsFile& file, const std::string& what,
                              const Options& options) {
  options.Validate();
  auto impl = std::make_shared<Impl>();
  const auto arch_it = file.metadata.find("stride.arch");
  if (arch_it == file.metadata.end())
    STRIDE_THROW_INPUT(what << ": __metadata__ lacks 'stride.arch'");
  const arch::Arch a = arch::ParseArch(arch_it->second, what);

  ModelInfo& info = impl->info;
  info.arch = a.name;
  const nlohmann::json input = ParseMetaJson(file, "stride.input", what);
  const std::string iw = what + ": stride.input";
  info.resolution = GetPositive(input, "resolution", iw);
  info.patch_size = GetBoundedInt(input, "patch_size", iw, 1, kMaxWindow);
  info.feature_stride = GetBoundedInt(input, "feature_stride", iw, 1, kMaxWindow);
  // Optional (older files lack it); when present it must match the graph.
  const bool has_offset = input.contains("feature_offset");
  const int feature_offset =
      has_offset ? GetBoundedInt(input, "feature_offset", iw, -kMaxWindow, kMaxWindow) : 0;
  if (!input.contains("heights") || !input["heights"].is_string() ||
      (input["heights"] != "raw" && input["heights"] != "relative"))
    STRIDE_THROW_INPUT(iw << ": 'heights' must be \"raw\" or \"relative\"");
  info.heights = input["heights"].get<std::string>();
  const nlohmann::json norm = ParseMetaJson(file, "stride.normalization", what);
  info.time_max = GetPositive(norm, "time_max", what + ": stride.normalization");
  info.energy_max = GetPositive(norm, "energy_max", what + ": stride.normalization");
  if (!file.metadata.count("stride.provenance"))
    STRIDE_THROW_INPUT(what << ": __metadata__ lacks 'stride.provenance'");

  Builder builder(file, what);
  // Map pass: one input value, 1 channel.
  std::map<std::string, int> map_values{{a.map_input, 0}};
  impl->map.num_values = 1;
  impl->map.channels = {1};
  std::map<int, Geometry> geometry{{0, Geometry{}}};
  builder.Compile(a.map_nodes, impl->map, map_values, &geometry, "map_pass", {a.map_output});
  if (!map_values.count(a.map_output))
    STRIDE_THROW_INPUT(what << ": map_pass output '" << a.map_output << "' is not a node");
  impl->map_input = 0;
  impl->map_output = map_values[a.map_output];
  const Geometry g = geometry[impl->map_output];
  impl->rf = static_cast<int>(g.rf), impl->stride = static_cast<int>(g.stride),
  impl->offset = static_cast<int>(g.offset);
  if (g.rf != info.patch_size || g.stride != info.feature_stride)
    STRIDE_THROW_INPUT(what << ": stride.input declares patch_size " << info.patch_size
                            << " and feature_stride " << info.feature_stride
                            << ", the map_pass graph has " << g.rf << " and " << g.stride);
  if (has_offset && g.offset != feature_offset)
    STRIDE_THROW_INPUT(iw << ": 'feature_offset' is " << feature_offset
                          << ", the map_pass graph's first feature window starts at cell "
                          << g.offset);
  info.feature_channels = impl->map.channels[impl->map_output];

  // Edge head: inputs "feature" (value 0) and "edges" (value 1).
  std::map<std::string, int> head_values{{"feature", 0}, {"edges", 1}};
  impl->head.num_values = 2;
  impl->head.channels = {info.feature_channels, 6};
  builder.Compile(a.head_nodes, impl->head, head_values, nullptr, "edge_head",
                  {a.time_output, a.energy_output, a.risk_output});
  impl->head_feature = 0, impl->head_edges = 1;
  auto output = [&](const std::string& name, const char* role) {
    const auto it = head_values.find(name);
    if (it == head_values.end() || it->second < 2)
      STRIDE_THROW_INPUT(what << ": edge_head output '" << role << "' names '" << name
                              << "', not a node");
    if (impl->head.channels[it->second] != 1)
      STRIDE_THROW_INPUT(what << ": edge_head output '" << role << "' (" << name
                              << ") must have 1 channel, has " << impl->head.channels[it->second]);
    return it->second;
  };
  impl->out_time = output(a.time_output, "time");
  impl->out_energy = output(a.energy_output, "energy");
  impl->out_risk = output(a.risk_output, a.risk_is_success ? "success" : "risk");
  impl->risk_is_success = a.risk_is_success;
  builder.CheckUnused();
  for (const auto& [name, tensor] : file.tensors)
    if (name.rfind(kCheckPrefix, 0) != 0 && tensor.dtype[0] == 'F')
      info.parameters += tensor.Count();
  for (Step& st : impl->map.steps) Pack(st, options.fft_convolution);
  for (Step& st : impl->head.steps) Pack(st, false);
  CheckWorkCaps(*impl, what);

  CostModel model(impl, options);
  if (options.verify_reference) {
    // The stored reference: a map at the model's resolution with origin (0, 0),
    // edges on it, and the normalised outputs PyTorch computed.
    auto find = [&](const char* name) -> const StoredTensor& {
      const auto it = file.tensors.find(name);
      if (it == file.tensors.end())
        STRIDE_THROW_INPUT(what << ": missing reference tensor '" << name << "'");
      return it->second;
    };
    const StoredTensor& map = find(kCheckMap);
    const StoredTensor& edges = find(kCheckEdges);
    const StoredTensor& expected = find(kCheckOutput);
    if (map.shape.size() != 2 || edges.shape.size() != 2 || edges.shape[1] != 6 ||
        expected.shape != std::vector<std::int64_t>{edges.shape[0], 3})
      STRIDE_THROW_INPUT(
          what << ": reference tensors must be map [H, W], edges [B, 6], output [B, 3]");
    CheckCheckCaps(*impl, map.shape[0], map.shape[1], edges.shape[0], what);
    MapView view{map.values.data(),
                 static_cast<int>(map.shape[0]),
                 static_cast<int>(map.shape[1]),
                 info.resolution,
                 0.0,
                 0.0};
    const FeatureMap features = model.ComputeFeatures(view);
    const std::vector<float> got = model.QueryEdges(features, edges.values, true);
    double worst = 0.0;
    std::int64_t worst_at = 0;
    for (std::size_t i = 0; i < got.size(); ++i) {
      const double err = std::abs(static_cast<double>(got[i]) - expected.values[i]) /
                         std::max(1.0, std::abs(static_cast<double>(expected.values[i])));
      if (!(err <= worst)) worst = err, worst_at = static_cast<std::int64_t>(i);
    }
    if (!(worst <= 1e-4))
      STRIDE_THROW_INPUT(what << ": reference check failed: output " << worst_at / 3 << ","
                              << worst_at % 3 << " is " << got[worst_at] << ", the file says "
                              << expected.values[worst_at] << " (error " << worst
                              << " > 1e-4): weights and stride.arch disagree");
    impl->info.check_max_error = worst;
    model.info_.check_max_error = worst;
  }
  return model;
}

FeatureMap CostModel::ComputeFeatures(const MapView& map, Workspace* workspace) const {
  FeatureMap f;
  ComputeFeatures(map, &f, workspace);
  return f;
}

void CostModel::ComputeFeatures(const MapView& map, FeatureMap* features,
                                Workspace* workspace) const {
  const Impl& m = *impl_;
  if (map.heights == nullptr || map.rows < m.rf || map.cols < m.rf)
    STRIDE_THROW_INPUT("map pass: the map ("
                       << map.rows << " x " << map.cols
                       << " cells) is smaller than the network's receptive field (" << m.rf << " x "
                       << m.rf << ")");
  if (!(std::abs(map.resolution - m.info.resolution) <= 1e-6 * m.info.resolution))
    STRIDE_THROW_INPUT("map pass: map resolution "
                       << map.resolution << " m differs from the model's " << m.info.resolution
                       << " m");
  const std::int64_t n = static_cast<std::int64_t>(map.rows) * map.cols;
  for (std::int64_t i = 0; i < n; ++i)
    if (!std::isfinite(map.heights[i]))
      STRIDE_THROW_INPUT("map pass: cell ("
                         << i / map.cols << ", " << i % map.cols
                         << ") is not finite (NaN = unknown): inpaint the map first");
  if (const Cost c = MapPassCost(m, map.rows, map.cols); !c.too_small.empty())
    STRIDE_THROW_INPUT("map pass: the map (" << map.rows << " x " << map.cols
                                             << " cells) is too small for this network: layer '"
                                             << c.too_small << "' would have an empty output");
  Workspace local;
  Workspace::Impl& ws = workspace != nullptr ? workspace->impl() : local.impl();
  ws.images.assign(m.map.num_values, Image{});
  Image& in = ws.images[0];
  in = Allocate(ws, 0, 1, map.rows, map.cols, map.cols, n);
  std::memcpy(in.data, map.heights, sizeof(float) * n);
  const kernels::KernelTable& k = kernels::SelectKernels(options_.isa);
  RunSection(m.map, ws, k, options_.num_threads, nullptr, 0, -1);
  const Image& out = ws.images[m.map_output];
  if (out.h < 1 || out.w < 1) STRIDE_THROW_INPUT("map pass: the map is too small for this network");
  FeatureMap& f = *features;
  f.channels = out.c, f.rows = out.h, f.cols = out.w;
  f.values.resize(static_cast<std::size_t>(out.c) * out.h * out.w);
  for (int c = 0; c < out.c; ++c)
    for (int y = 0; y < out.h; ++y)
      std::memcpy(&f.values[(static_cast<std::size_t>(c) * out.h + y) * out.w],
                  out.data + c * out.ps + y * out.rs, sizeof(float) * out.w);
  f.resolution = map.resolution, f.origin_x = map.origin_x, f.origin_y = map.origin_y;
  f.stride = m.stride, f.offset = m.offset, f.window = m.rf;
}

std::vector<float> CostModel::PatchFeature(const float* patch, Workspace* workspace) const {
  const int p = impl_->rf;
  const FeatureMap f = ComputeFeatures({patch, p, p, impl_->info.resolution, 0.0, 0.0}, workspace);
  const double centre = (p - 1) / 2.0 * impl_->info.resolution;
  const auto [u, v] = FeatureIndex(f, centre, centre);
  std::vector<float> out(f.channels);
  for (int c = 0; c < f.channels; ++c) out[c] = f.At(c, u, v);
  return out;
}

std::pair<int, int> CostModel::FeatureIndex(const FeatureMap& f, double x, double y) const {
  auto index = [&](double pos, double origin, int size) {
    // The rule of terrain's FeatureWindowAt: the start's cell, then the
    // feature centred nearest to it, ties towards the lower index.
    const double cell = std::floor((pos - origin) / f.resolution + 0.5);
    const double u = std::ceil((cell - f.offset - (f.window - 1) / 2.0) / f.stride - 0.5);
    return static_cast<int>(std::clamp(u, 0.0, static_cast<double>(size - 1)));
  };
  return {index(x, f.origin_x, f.rows), index(y, f.origin_y, f.cols)};
}

void CostModel::QueryEdges(const FeatureMap& f, const float* edges, std::int64_t count, float* out,
                           bool normalized, Workspace* workspace) const {
  const Impl& m = *impl_;
  if (f.channels != m.info.feature_channels || f.stride != m.stride || f.window != m.rf ||
      f.values.size() != static_cast<std::size_t>(f.channels) * f.rows * f.cols || f.rows < 1 ||
      f.cols < 1)
    STRIDE_THROW_INPUT("edge query: the feature map does not come from this model");
  for (std::int64_t i = 0; i < 6 * count; ++i)
    if (!std::isfinite(edges[i]))
      STRIDE_THROW_INPUT("edge query: edge " << i / 6 << " has a non-finite value in column "
                                             << i % 6);
  const kernels::KernelTable& k = kernels::SelectKernels(options_.isa);
  constexpr std::int64_t kChunk = 1024;  // edges per pass: keeps the head's buffers in L2
  const double tmax = normalized ? 1.0 : m.info.time_max,
               emax = normalized ? 1.0 : m.info.energy_max;
  auto run = [&](std::int64_t begin, std::int64_t end, Workspace::Impl& ws) {
    for (std::int64_t b0 = begin; b0 < end; b0 += kChunk) {
      const std::int64_t n = std::min(kChunk, end - b0);
      ws.images.assign(m.head.num_values, Image{});
      Image& feat = ws.images[0];
      feat = Allocate(ws, 0, f.channels, 1, static_cast<int>(n), n, n);
      for (std::int64_t b = 0; b < n; ++b) {
        const float* e = edges + 6 * (b0 + b);
        const auto [u, v] = FeatureIndex(f, e[0], e[1]);
        const std::size_t base = static_cast<std::size_t>(u) * f.cols + v;
        const std::size_t plane = static_cast<std::size_t>(f.rows) * f.cols;
        for (int c = 0; c < f.channels; ++c)
          feat.data[c * feat.ps + b] = f.values[c * plane + base];
      }
      ws.images[1] = Image{6, 1, static_cast<int>(n), n, n, nullptr};
      RunSection(m.head, ws, k, 1, edges + 6 * b0, n, 1);
      const Image& t = ws.images[m.out_time];
      const Image& en = ws.images[m.out_energy];
      const Image& r = ws.images[m.out_risk];
      for (std::int64_t b = 0; b < n; ++b) {
        float* o = out + 3 * (b0 + b);
        o[0] = static_cast<float>(t.data[b] * tmax);
        o[1] = static_cast<float>(en.data[b] * emax);
        o[2] = m.risk_is_success ? 1.0f - r.data[b] : r.data[b];
      }
    }
  };
  const int threads =
      static_cast<int>(std::min<std::int64_t>(options_.num_threads, (count + kChunk - 1) / kChunk));
  if (threads <= 1) {
    Workspace local;
    run(0, count, workspace != nullptr ? workspace->impl() : local.impl());
    return;
  }
  // One scratch space per thread, kept in the caller's workspace when given.
  std::vector<Workspace::Impl> local_spaces;
  std::vector<Workspace::Impl>& spaces =
      workspace != nullptr ? workspace->impl().threads : local_spaces;
  if (static_cast<int>(spaces.size()) < threads) spaces.resize(threads);
  ParallelForIndexed(threads, count, kChunk,
                     [&](std::int64_t b, std::int64_t e, int slot) { run(b, e, spaces[slot]); });
}

std::vector<float> CostModel::QueryEdges(const FeatureMap& features,
                                         const std::vector<float>& edges, bool normalized) const {
  if (edges.size() % 6 != 0)
    STRIDE_THROW_INPUT("edge query: expected [B x 6] values, got " << edges.size());
  std::vector<float> out(edges.size() / 2);
  QueryEdges(features, edges.data(), static_cast<std::int64_t>(edges.size() / 6), out.data(),
             normalized);
  return out;
}

}  // namespace stride::inference
