#include "stride/inference/cost_model.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "arch.h"
#include "executor.h"
#include "graph.h"
#include "graph_compiler.h"
#include "kernels.h"
#include "strict_json.h"
#include "stride/core/error.h"
#include "thread_pool.h"

namespace stride::inference {
namespace {

constexpr const char* kCheckMap = "stride.check.map";
constexpr const char* kCheckEdges = "stride.check.edges";
constexpr const char* kCheckOutput = "stride.check.output";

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

}  // namespace

Workspace::Workspace() : impl_(std::make_unique<Impl>()) {}
Workspace::~Workspace() = default;
Workspace::Workspace(Workspace&&) noexcept = default;
Workspace& Workspace::operator=(Workspace&&) noexcept = default;

void CheckEdgeShape(const std::vector<std::size_t>& shape, const std::string& what) {
  if (shape.size() == 2 && shape[1] == 6) return;
  std::ostringstream got;
  for (std::size_t k = 0; k < shape.size(); ++k) got << (k ? ", " : "") << shape[k];
  STRIDE_THROW_INPUT(
      what << ": edges must be an array [B, 6] (start x, y, yaw, goal x, y, yaw), got "
           << "shape [" << got.str() << "]");
}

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
  if (precision != "fp32" && precision != "bf16")
    STRIDE_THROW_INPUT("CostModel::Options: precision must be fp32 or bf16, got '" << precision
                                                                                   << "'");
}

CostModel::CostModel(std::shared_ptr<const Impl> impl, Options options)
    : impl_(std::move(impl)), options_(std::move(options)), info_(impl_->info) {
  options_.Validate();
  const kernels::PrecisionChoice choice =
      kernels::SelectPrecision(kernels::SelectKernels(options_.isa), options_.precision);
  kernels_ = choice.kernels;
  bf16_ = choice.bf16;
  info_.isa = kernels_->name;
  info_.precision = bf16_ ? "bf16" : "fp32";
  info_.precision_note = choice.note;
  if (bf16_) {
    // The bf16 weights, once per loaded model; a model made with other
    // options shares them (Impl is immutable but for this one-time fill,
    // which no reader of the fp32 weights touches).
    std::call_once(impl_->bf16_packed, [this] {
      Impl& m = const_cast<Impl&>(*impl_);
      for (Step& st : m.map.steps)
        if (st.bf16) PackBf16(st);
    });
  }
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
  if (input.contains("reference")) {
    if (!input["reference"].is_string() ||
        (input["reference"] != "none" && input["reference"] != "map_median"))
      STRIDE_THROW_INPUT(iw << ": 'reference' must be \"none\" or \"map_median\"");
    info.reference = input["reference"].get<std::string>();
  }
  const nlohmann::json norm = ParseMetaJson(file, "stride.normalization", what);
  info.time_max = GetPositive(norm, "time_max", what + ": stride.normalization");
  info.energy_max = GetPositive(norm, "energy_max", what + ": stride.normalization");
  if (!file.metadata.count("stride.provenance"))
    STRIDE_THROW_INPUT(what << ": __metadata__ lacks 'stride.provenance'");

  GraphCompiler builder(file, what);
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
  // A conv that reads the heights (directly or through pools, affine steps
  // and concats) stays fp32: raw heights of a real map (hundreds of metres)
  // lose a fraction of a metre in bf16. The convs after it run in bf16.
  std::vector<bool> heights(impl->map.num_values, false);
  heights[impl->map_input] = true;
  for (Step& st : impl->map.steps) {
    Pack(st, options.fft_convolution);
    const bool reads_heights =
        std::any_of(st.in.begin(), st.in.end(), [&](int v) { return heights[v]; });
    st.bf16 = st.kind == Kind::kConv && !reads_heights;
    heights[st.out] = reads_heights && st.kind != Kind::kConv;
  }
  for (Step& st : impl->head.steps) Pack(st, false);
  impl->split = SplitTrunk(impl->head, impl->head_feature);
  CheckWorkCaps(*impl, what);

  // The reference check holds fp32 to 1e-4; bf16 is checked against fp32
  // by the tests (inference/README.md, "bf16").
  Options fp32 = options;
  fp32.precision = "fp32";
  CostModel model(impl, fp32);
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
  return options.precision == fp32.precision ? model : CostModel(impl, options);
}

float CostModel::ReferenceHeight(const MapView& map) const {
  // A relative network ignores a constant offset, so taking one off costs
  // nothing and keeps float32 precision on a map at any altitude.
  const bool subtract = impl_->info.reference == "map_median" || impl_->info.heights == "relative";
  if (!subtract || map.heights == nullptr || map.rows < 1 || map.cols < 1) return 0.0f;
  const std::int64_t n = static_cast<std::int64_t>(map.rows) * map.cols;
  std::vector<float> v(map.heights, map.heights + n);
  std::erase_if(v, [](float h) { return !std::isfinite(h); });
  if (v.empty()) return 0.0f;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>((v.size() - 1) / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

FeatureMap CostModel::ComputeMapFeatures(const MapView& map, Workspace* workspace) const {
  return ComputeMapFeatures(map, ReferenceHeight(map), workspace);
}

FeatureMap CostModel::ComputeMapFeatures(const MapView& map, float reference,
                                         Workspace* workspace) const {
  FeatureMap f;
  CheckMapInput(*impl_, map, reference);
  MapPass(map, reference, {0, 0, map.rows, map.cols}, &f, workspace);
  return f;
}

FeatureMap CostModel::ComputeFeatures(const MapView& map, Workspace* workspace) const {
  FeatureMap f;
  ComputeFeatures(map, &f, workspace);
  return f;
}

void CheckMapInput(const CostModel::Impl& m, const MapView& map, float reference) {
  if (!std::isfinite(reference))
    STRIDE_THROW_INPUT("map pass: the reference height must be finite, got " << reference);
  if (map.heights == nullptr || map.rows < m.rf || map.cols < m.rf)
    STRIDE_THROW_INPUT("map pass: the map ("
                       << map.rows << " x " << map.cols
                       << " cells) is smaller than the network's receptive field (" << m.rf << " x "
                       << m.rf << ")");
  if (!(std::abs(map.resolution - m.info.resolution) <= 1e-6 * m.info.resolution))
    STRIDE_THROW_INPUT("map pass: map resolution "
                       << map.resolution << " m differs from the model's " << m.info.resolution
                       << " m");
  // What the network reads is the height minus the reference (the same
  // float for a reference of 0).
  // As the edges' check: an integer test without branches (vectorised)
  // says whether to look for the cell at all (1% of a bf16 map pass before).
  const std::int64_t n = static_cast<std::int64_t>(map.rows) * map.cols;
  unsigned any_bad = 0;
  for (std::int64_t i = 0; i < n; ++i)
    any_bad |=
        (std::bit_cast<std::uint32_t>(map.heights[i] - reference) & 0x7f800000u) == 0x7f800000u;
  if (any_bad == 0) return;
  for (std::int64_t i = 0; i < n; ++i)
    if (!std::isfinite(map.heights[i] - reference))
      STRIDE_THROW_INPUT("map pass: cell ("
                         << i / map.cols << ", " << i % map.cols
                         << ") is not finite (NaN = unknown): inpaint the map first");
}

void CostModel::ComputeFeatures(const MapView& map, FeatureMap* features,
                                Workspace* workspace) const {
  CheckMapInput(*impl_, map, 0.0f);
  MapPass(map, 0.0f, {0, 0, map.rows, map.cols}, features, workspace);
}

void CostModel::MapPass(const MapView& map, float reference, const CellRect& crop,
                        FeatureMap* features, Workspace* workspace) const {
  const Impl& m = *impl_;
  STRIDE_CHECK(crop.row0 >= 0 && crop.col0 >= 0 && crop.rows >= m.rf && crop.cols >= m.rf &&
               crop.row0 + crop.rows <= map.rows && crop.col0 + crop.cols <= map.cols);
  if (const Cost c = MapPassCost(m, crop.rows, crop.cols); !c.too_small.empty())
    STRIDE_THROW_INPUT("map pass: the map (" << crop.rows << " x " << crop.cols
                                             << " cells) is too small for this network: layer '"
                                             << c.too_small << "' would have an empty output");
  Workspace local;
  Workspace::Impl& ws = workspace != nullptr ? workspace->impl() : local.impl();
  ws.images.assign(m.map.num_values, Image{});
  Image& in = ws.images[0];
  in = Allocate(ws, 0, 1, crop.rows, crop.cols, crop.cols,
                static_cast<std::int64_t>(crop.rows) * crop.cols);
  // Rows spread over the threads as the first layer spreads its own, so
  // that each thread's share lands in the cache of the core that reads it
  // (copied on one thread, the other core's first conv rows were all misses
  // to this one's cache): stride_net's 2-thread pass 1.65 -> 1.62 ms.
  ParallelFor(options_.num_threads, crop.rows, 1, [&](std::int64_t i0, std::int64_t i1) {
    for (std::int64_t i = i0; i < i1; ++i) {
      const float* src = map.heights + (crop.row0 + i) * map.cols + crop.col0;
      float* dst = in.data + i * crop.cols;
      if (reference == 0.0f) {
        std::memcpy(dst, src, sizeof(float) * crop.cols);
      } else {
        for (int j = 0; j < crop.cols; ++j) dst[j] = src[j] - reference;
      }
    }
  });

  const kernels::KernelTable& k = *kernels_;
  FeatureMap& f = *features;
  // The last conv writes the features into f.values where it can; else
  // they are copied there.
  ws.sink = &f.values, ws.sink_value = m.map_output, ws.sink_written = false;
  RunSection(m.map, ws, k, options_.num_threads, nullptr, 0, -1, bf16_);
  ws.sink = nullptr;
  const Image& out = ws.images[m.map_output];
  if (out.h < 1 || out.w < 1) STRIDE_THROW_INPUT("map pass: the map is too small for this network");
  f.channels = out.c, f.rows = out.h, f.cols = out.w;
  if (!ws.sink_written) {
    f.values.resize(static_cast<std::size_t>(out.c) * out.h * out.w);
    for (int c = 0; c < out.c; ++c)
      for (int y = 0; y < out.h; ++y)
        std::memcpy(&f.values[(static_cast<std::size_t>(c) * out.h + y) * out.w],
                    out.data + c * out.ps + y * out.rs, sizeof(float) * out.w);
  }
  f.resolution = map.resolution;
  f.origin_x = map.origin_x + crop.row0 * map.resolution;
  f.origin_y = map.origin_y + crop.col0 * map.resolution;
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

namespace {

// floor(x) as an integer without a libm call (the library is built for the
// baseline ISA, which has no rounding instruction) and without a branch
// (half the edges would mispredict one, and starts near the border the
// grid's clamp: 18 ns an edge): exact below 2^62 in magnitude, saturated
// beyond, which no caller can tell from the truth (they clamp to a grid).
inline std::int64_t FloorInt(double x) {
  x = x > -0x1p62 ? x : -0x1p62;  // maxsd and minsd
  x = x < 0x1p62 ? x : 0x1p62;
  const std::int64_t i = static_cast<std::int64_t>(x);
  return i - static_cast<std::int64_t>(static_cast<double>(i) > x);
}

// The start's cell along one axis (see FeatureIndex).
inline std::int64_t CellOf(const FeatureMap& f, double pos, double origin) {
  return FloorInt((pos - origin) / f.resolution + 0.5);
}

// The feature along one axis of a start in `cell`: the one centred nearest
// to it, ties towards the lower index (ceil(x) is -floor(-x)), clamped to the
// grid in integers (without a branch).
inline int FeatureOfCell(const FeatureMap& f, std::int64_t cell, int size) {
  const std::int64_t u =
      -FloorInt((f.offset + (f.window - 1) / 2.0 - static_cast<double>(cell)) / f.stride + 0.5);
  return static_cast<int>(std::min<std::int64_t>(std::max<std::int64_t>(u, 0), size - 1));
}

}  // namespace

std::pair<int, int> CostModel::FeatureIndex(const FeatureMap& f, double x, double y) const {
  // The rule of terrain's FeatureWindowAt: the start's cell, then the
  // feature centred nearest to it.
  return {FeatureOfCell(f, CellOf(f, x, f.origin_x), f.rows),
          FeatureOfCell(f, CellOf(f, y, f.origin_y), f.cols)};
}

void CostModel::QueryEdges(const FeatureMap& f, const float* edges, std::int64_t count, float* out,
                           bool normalized, Workspace* workspace) const {
  const Impl& m = *impl_;
  if (f.channels != m.info.feature_channels || f.stride != m.stride || f.window != m.rf ||
      f.values.size() != static_cast<std::size_t>(f.channels) * f.rows * f.cols || f.rows < 1 ||
      f.cols < 1)
    STRIDE_THROW_INPUT("edge query: the feature map does not come from this model");
  // A float is not finite when its exponent bits are all set: an integer
  // test without branches (vectorised) says whether to look for it at all.
  unsigned any_bad = 0;
  for (std::int64_t i = 0; i < 6 * count; ++i)
    any_bad |= (std::bit_cast<std::uint32_t>(edges[i]) & 0x7f800000u) == 0x7f800000u;
  if (any_bad != 0)
    for (std::int64_t i = 0; i < 6 * count; ++i)
      if (!std::isfinite(edges[i]))
        STRIDE_THROW_INPUT("edge query: edge " << i / 6 << " has a non-finite value in column "
                                               << i % 6);
  const kernels::KernelTable& k = *kernels_;
  constexpr std::int64_t kChunk = 1024;  // edges per pass: keeps the head's buffers in L2
  const double tmax = normalized ? 1.0 : m.info.time_max,
               emax = normalized ? 1.0 : m.info.energy_max;
  // Without a caller's workspace, this thread's own: a planner asking for one
  // edge at a time allocates nothing after its first query.
  thread_local Workspace::Impl own;
  Workspace::Impl& ws = workspace != nullptr ? workspace->impl() : own;
  // Every edge's feature cell, and the edges in the order of their cells'
  // rows or cells (a stable counting sort): a chunk's gathers then read a
  // few rows of each feature plane, from L1, instead of lines all over the
  // planes (MBs, one line per edge and channel). An edge's costs do not
  // depend on the order; they go to the edge's own place.
  std::vector<std::int32_t>& cell = ws.edge_cells;
  std::vector<std::int32_t>& order = ws.edge_order;
  cell.resize(static_cast<std::size_t>(count));
  order.resize(static_cast<std::size_t>(count));
  // With at least two edges per cell (the split head below), the order of
  // the cells themselves: a vector's edges then share a cell or two, and
  // KernelTable::gather permutes two vectors of a plane for them. `key`:
  // each edge's cell or row.
  const std::int64_t cells = static_cast<std::int64_t>(f.rows) * f.cols;
  const bool split = m.split.on && count >= 2 * cells;
  std::vector<std::int32_t>& key = ws.edge_keys;
  key.resize(static_cast<std::size_t>(count));
  if (count < 64) {
    for (std::int64_t b = 0; b < count; ++b) {
      const auto [u, v] = FeatureIndex(f, edges[6 * b], edges[6 * b + 1]);
      cell[b] = u * f.cols + v;
      key[b] = split ? cell[b] : u;
    }
  } else {
    // The feature of each cell along each axis, tabled from the first cell
    // of feature 0's window to the last of the last feature's: cells
    // beyond clamp to the ends (their features are the grid's first and
    // last).
    std::vector<std::int32_t>& ux = ws.row_feature;
    std::vector<std::int32_t>& vy = ws.col_feature;
    const std::int64_t tx = static_cast<std::int64_t>(f.rows - 1) * f.stride + f.window,
                       ty = static_cast<std::int64_t>(f.cols - 1) * f.stride + f.window;
    ux.resize(static_cast<std::size_t>(tx));
    vy.resize(static_cast<std::size_t>(ty));
    for (std::int64_t c = 0; c < tx; ++c) ux[c] = FeatureOfCell(f, f.offset + c, f.rows);
    for (std::int64_t c = 0; c < ty; ++c) vy[c] = FeatureOfCell(f, f.offset + c, f.cols);
    // On the query's threads: 4 ns an edge.
    ParallelFor(options_.num_threads, count, 8192, [&](std::int64_t b0, std::int64_t b1) {
      for (std::int64_t b = b0; b < b1; ++b) {
        const std::int64_t i = CellOf(f, edges[6 * b], f.origin_x) - f.offset,
                           j = CellOf(f, edges[6 * b + 1], f.origin_y) - f.offset;
        const std::int32_t u = ux[std::min<std::int64_t>(std::max<std::int64_t>(i, 0), tx - 1)];
        cell[b] = u * f.cols + vy[std::min<std::int64_t>(std::max<std::int64_t>(j, 0), ty - 1)];
        key[b] = split ? cell[b] : u;
      }
    });
  }
  if (count > 1) {
    const std::int64_t keys = split ? cells : f.rows;
    std::vector<std::int32_t>& first = ws.row_first;  // per key: its first place in `order`
    first.assign(static_cast<std::size_t>(keys) + 1, 0);
    for (std::int64_t b = 0; b < count; ++b) ++first[key[b] + 1];
    for (std::int64_t u = 0; u < keys; ++u) first[u + 1] += first[u];
    for (std::int64_t b = 0; b < count; ++b) order[first[key[b]]++] = static_cast<std::int32_t>(b);
  } else if (count == 1) {
    order[0] = 0;
  }
  // With many edges per feature cell, the trunk layer's sums over the
  // features once per cell (HeadSplit): a third of the head's multiply-adds
  // per edge become a gather. The same bits either way.
  const Section& head = split ? m.split.head : m.head;
  const std::int64_t sums_plane = RoundUp(cells + kernels::kSlack, 16);
  if (split) {
    const Step& cs = m.split.cell;
    ws.cell_sums.resize(static_cast<std::size_t>(cs.blocks * kernels::kBlock * sums_plane));
    static const std::int64_t kTap0[1] = {0};
    kernels::ConvArgs a;
    a.in = f.values.data(), a.in_plane = cells, a.in_channels = cs.cin;
    a.taps = kTap0, a.num_taps = 1;
    a.weights = cs.packed.data(), a.bias = cs.packed_bias.data(), a.blocks = cs.blocks;
    a.channels = cs.cout, a.out = ws.cell_sums.data(), a.out_plane = sums_plane;
    // Whole pixel tiles up to `whole`: a tile reads a tile's pixels from its
    // start, which past `whole` could leave the features' last plane; the
    // rest pixel by pixel (fewer than half a tile per call).
    const std::int64_t tile = k.pixel_block, whole = cells / tile * tile;
    ParallelFor(options_.num_threads, whole, tile,
                [&](std::int64_t b, std::int64_t e) { k.conv(a, b, e); });
    for (std::int64_t q = whole; q < cells; q += tile / 2 - 1)
      k.conv(a, q, std::min(cells, q + tile / 2 - 1));
  }
  auto run = [&](std::int64_t begin, std::int64_t end, Workspace::Impl& ts) {
    for (std::int64_t b0 = begin; b0 < end; b0 += kChunk) {
      const std::int64_t n = std::min(kChunk, end - b0);
      const std::int32_t* which = order.data() + b0;
      ts.images.assign(head.num_values, Image{});
      // The chunk's edges, and the cell of each.
      std::vector<float>& rows = ts.edge_rows;
      std::vector<std::int32_t>& at = ts.cells;
      rows.resize(static_cast<std::size_t>(6 * n));
      at.resize(static_cast<std::size_t>(n));
      for (std::int64_t b = 0; b < n; ++b) {
        std::copy_n(edges + 6 * static_cast<std::int64_t>(which[b]), 6, rows.data() + 6 * b);
        at[b] = cell[which[b]];
      }
      // The start's features (or the trunk's sums over them) of each edge,
      // one channel plane at a time.
      const float* from = f.values.data();
      std::int64_t from_plane = cells;
      int value = m.head_feature;
      if (split) {
        from = ws.cell_sums.data(), from_plane = sums_plane;
        value = head.steps[m.split.trunk].out;
      }
      Image& to = ts.images[value];
      to = Allocate(ts, value, head.channels[value], 1, static_cast<int>(n), n, n);
      k.gather(from, from_plane, cells, to.c, at.data(), n, to.data, to.ps);
      ts.images[1] = Image{6, 1, static_cast<int>(n), n, n, nullptr};
      RunSection(head, ts, k, 1, rows.data(), n, 1);
      const Image& t = ts.images[m.out_time];
      const Image& en = ts.images[m.out_energy];
      const Image& r = ts.images[m.out_risk];
      for (std::int64_t b = 0; b < n; ++b) {
        float* o = out + 3 * static_cast<std::int64_t>(which[b]);
        o[0] = static_cast<float>(t.data[b] * tmax);
        o[1] = static_cast<float>(en.data[b] * emax);
        o[2] = m.risk_is_success ? 1.0f - r.data[b] : r.data[b];
      }
    }
  };
  const int threads =
      static_cast<int>(std::min<std::int64_t>(options_.num_threads, (count + kChunk - 1) / kChunk));
  if (threads <= 1) {
    run(0, count, ws);
    return;
  }
  // One scratch space per thread.
  std::vector<Workspace::Impl>& spaces = ws.threads;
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
