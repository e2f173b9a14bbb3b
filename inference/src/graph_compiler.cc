#include "graph_compiler.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "fft_conv.h"
#include "stride/core/error.h"

namespace stride::inference {

using arch::Op;
using kernels::kBlock;
using kernels::kSlack;

namespace {

bool IsFloatDtype(const std::string& d) {
  return d == "F32" || d == "F16" || d == "BF16" || d == "F64";
}

bool IsNonDecreasing(kernels::Epilogue e, float alpha) {
  switch (e) {
    case kernels::Epilogue::kNone:
      return false;  // nothing to move
    case kernels::Epilogue::kLeakyRelu:
    case kernels::Epilogue::kElu:
      return alpha >= 0.0f;
    default:
      return true;
  }
}

}  // namespace

const StoredTensor& GraphCompiler::Tensor(const std::string& node, const std::string& param,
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
void GraphCompiler::Compile(const std::vector<arch::Node>& nodes, Section& s,
                            std::map<std::string, int>& values, std::map<int, Geometry>* geometry,
                            const std::string& section, const std::vector<std::string>& outputs) {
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
          if (step.kh != step.kw || step.sh != step.sw || step.ph != step.pw || step.dh != step.dw)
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
            p != nullptr && p->epilogue == kernels::Epilogue::kNone && !p->pooled) {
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
      case Op::kElu:
      case Op::kSigmoid:
      case Op::kSoftplus:
      case Op::kTanh: {
        // Fused into the producing convolution's (or pool's) epilogue when it
        // alone reads it.
        Step* p = fusable(Kind::kConv);
        if (p == nullptr) p = fusable(Kind::kPool);
        if (p != nullptr) {
          // After a fused pool the activation comes after the pooling.
          kernels::Epilogue& slot = p->pooled ? p->pool_epilogue : p->epilogue;
          if (slot == kernels::Epilogue::kNone) {
            slot = EpilogueFor(n.op);
            (p->pooled ? p->pool_alpha : p->alpha) = n.alpha;
            values[n.name] = p->out;
            readers[p->out] = consumers[n.name];
            continue;
          }
        }
        step.kind = Kind::kActivation;
        step.activation = EpilogueFor(n.op);
        step.alpha = n.alpha;
        step.out = new_value(c_in);
        if (geometry) (*geometry)[step.out] = (*geometry)[in[0]];
        break;
      }
      case Op::kMaxPool2d:
      case Op::kAvgPool2d: {
        if (geometry == nullptr) STRIDE_THROW_INPUT(where << ": pooling belongs in the map pass");
        step.kind = Kind::kPool;
        step.max_pool = n.op == Op::kMaxPool2d;
        step.kh = n.kernel[0], step.kw = n.kernel[1], step.sh = n.stride[0], step.sw = n.stride[1];
        if (step.kh != step.kw || step.sh != step.sw)
          STRIDE_THROW_INPUT(where << ": map-pass layers must be square (same rows and cols)");
        // max(f(a), f(b)) = f(max(a, b)) for a non-decreasing activation f:
        // a max pool after conv + f computes f after the pool instead, on
        // k^2 / s^2 times fewer values (stride_net's ELU before its 2x2 pool).
        if (Step* p = fusable(Kind::kConv);
            p != nullptr && step.max_pool && IsNonDecreasing(p->epilogue, p->alpha)) {
          step.epilogue = p->epilogue, step.alpha = p->alpha;
          p->epilogue = kernels::Epilogue::kNone, p->alpha = 0.0f;
        }
        step.out = new_value(c_in);
        const Geometry g = (*geometry)[in[0]];
        (*geometry)[step.out] =
            CheckedGeometry({g.stride * step.sh, g.rf + (step.kh - 1) * g.stride, g.offset}, where);
        // A pool with disjoint windows (kernel <= stride) after a direct
        // stride-1 conv that only it reads runs inside that conv (see
        // Step::pooled): stride_net's pool, ArtPlanner's first. Overlapping
        // windows would recompute conv rows at every band's edge (25% more
        // work for ArtPlanner's 3x3 stride-1 pool: measured slower).
        if (Step* p = fusable(Kind::kConv); p != nullptr && !p->pooled && step.kh <= step.sh &&
                                            p->kh < kFftMinKernel && p->sh == 1 && p->sw == 1 &&
                                            p->ph == 0 && p->pw == 0) {
          p->pooled = true;
          p->pool_k = step.kh, p->pool_s = step.sh, p->pool_max = step.max_pool;
          p->pool_epilogue = step.epilogue, p->pool_alpha = step.alpha;
          p->out = step.out;
          values[n.name] = step.out;
          readers[step.out] = consumers[n.name];
          producer[step.out] = producer[in[0]];
          continue;
        }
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
  for (Step& st : s.steps) st.readers = readers[st.out];
}

void GraphCompiler::CheckUnused() const {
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

Geometry GraphCompiler::CheckedGeometry(const Geometry& g, const std::string& where) {
  if (g.rf > kMaxWindow || g.stride > kMaxWindow || g.offset < -kMaxWindow || g.offset > kMaxWindow)
    STRIDE_THROW_INPUT(where << ": receptive field " << g.rf << ", stride " << g.stride
                             << " or offset " << g.offset << " exceeds " << kMaxWindow << " cells");
  return g;
}

void GraphCompiler::CheckZeroSum(const Step& step, const std::string& where) const {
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

HeadSplit SplitTrunk(const Section& head, int feature) {
  HeadSplit split;
  auto reads = [&](const Step& st, int v) {
    return std::find(st.in.begin(), st.in.end(), v) != st.in.end();
  };
  const auto readers_of = [&](int v) {
    return std::count_if(head.steps.begin(), head.steps.end(),
                         [&](const Step& st) { return reads(st, v); });
  };
  const auto concat = std::find_if(head.steps.begin(), head.steps.end(), [&](const Step& st) {
    return st.kind == Kind::kConcat && st.in.size() == 2 && st.in[0] == feature &&
           st.in[1] != feature;
  });
  if (concat == head.steps.end() || readers_of(feature) != 1 || concat->readers != 1) return split;
  const auto trunk = std::find_if(head.steps.begin(), head.steps.end(),
                                  [&](const Step& st) { return reads(st, concat->out); });
  if (trunk == head.steps.end() || trunk->kind != Kind::kConv || trunk->fft ||
      trunk->in.size() != 1 || trunk->kh != 1 || trunk->kw != 1 || trunk->pooled)
    return split;
  const int cf = head.channels[feature], cm = head.channels[concat->in[1]];
  if (cf < 1 || cm < 1 || cf + cm != trunk->cin) return split;
  // The packed weights [block][ci][kBlock] of channels [c0, c0 + n).
  auto part = [&](int c0, int n) {
    std::vector<float> w(static_cast<std::size_t>(trunk->blocks) * n * kBlock);
    for (int b = 0; b < trunk->blocks; ++b)
      std::copy_n(trunk->packed.begin() + (static_cast<std::size_t>(b) * trunk->cin + c0) * kBlock,
                  static_cast<std::size_t>(n) * kBlock,
                  w.begin() + static_cast<std::size_t>(b) * n * kBlock);
    return w;
  };
  split.cell = *trunk;
  split.cell.name = trunk->name + " (feature part, per cell)";
  split.cell.in = {feature};
  split.cell.cin = cf;
  split.cell.packed = part(0, cf);
  split.cell.epilogue = kernels::Epilogue::kNone;
  split.head.num_values = head.num_values;
  split.head.channels = head.channels;
  for (const Step& st : head.steps) {
    if (&st == &*concat) continue;
    split.head.steps.push_back(st);
    if (&st != &*trunk) continue;
    Step& t = split.head.steps.back();
    t.in = {concat->in[1]};
    t.cin = cm;
    t.packed = part(cf, cm);
    t.accumulate = true;
    split.trunk = static_cast<int>(split.head.steps.size()) - 1;
  }
  // The steps keep their order: the trunk came after the concat, and that
  // after m's producer.
  split.on = true;
  return split;
}

void PackBf16(Step& st) {
  if (st.kind != Kind::kConv) return;
  const int taps = st.kh * st.kw, pairs = (st.cin + 1) / 2;
  st.packed_bf16.assign(static_cast<std::size_t>(st.blocks) * pairs * taps * kBlock, 0u);
  for (int b = 0; b < st.blocks; ++b)
    for (int ci = 0; ci < st.cin; ++ci)
      for (int t = 0; t < taps; ++t)
        for (int lane = 0; lane < kBlock; ++lane) {
          const std::size_t from =
              ((static_cast<std::size_t>(b) * st.cin + ci) * taps + t) * kBlock;
          const std::size_t to =
              ((static_cast<std::size_t>(b) * pairs + ci / 2) * taps + t) * kBlock;
          st.packed_bf16[to + lane] |= std::uint32_t{kernels::ToBf16(st.packed[from + lane])}
                                       << (16 * (ci % 2));
        }
  if (st.fft) PrepareFftBf16(st);
}

namespace {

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
        if (st.pooled) {  // the pooled output; bands of rows as scratch (at most the whole)
          if (oh < st.pool_k || ow < st.pool_k) {
            cost.too_small = st.name;
            return cost;
          }
          step_scratch += Buffer(st.cout, npix);
          out.h = std::floor((oh - st.pool_k) / st.pool_s) + 1;
          out.w = std::floor((ow - st.pool_k) / st.pool_s) + 1;
          out.rs = out.w;
          cost.flops += out.c * out.h * out.w * st.pool_k * st.pool_k;
        } else if (RepacksOutput(st, static_cast<std::int64_t>(rs),
                                 static_cast<std::int64_t>(ow))) {
          step_scratch += Buffer(st.cout, npix);
          out.h = std::floor((oh - 1) / st.sh) + 1, out.w = std::floor((ow - 1) / st.sw) + 1;
          out.rs = out.w;
        }
        if (st.fft) {  // the stages' scratch (fa, fb and a product buffer pair of RunFftConv)
          const double t = kFftN - st.kh + 1;
          const double tiles = std::ceil(oh / t) * std::ceil(ow / t);
          const double stage =
              std::max({kFftN * st.cin * tiles * kFftN,
                        2.0 * kFftN * kFftBinsJ * std::max(st.cin, st.cout) * (tiles + kBlock),
                        2.0 * kFftBinsJ * st.cout * tiles * t});
          step_scratch +=
              4.0 * (2 * (stage + 64 * 2 * kFftN) + 2 * (tiles + kBlock) * (2.0 * st.cout + 80));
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

}  // namespace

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

}  // namespace stride::inference
