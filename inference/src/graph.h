#pragma once

// The compiled layer graph, shared by the graph compiler (graph_compiler.cc),
// the executor (executor.cc), the FFT convolution (fft_conv.cc) and the public
// API (cost_model.cc): executable steps after BatchNorm folding and activation
// fusion, the images they read and write, and the scratch memory of a caller.

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "arch.h"
#include "kernels.h"
#include "large_pages.h"
#include "stride/inference/cost_model.h"

namespace stride::inference {

inline std::int64_t RoundUp(std::int64_t x, std::int64_t m) { return (x + m - 1) / m * m; }

/// An image in the wide layout of kernels.h; data lives in a Workspace buffer.
struct Image {
  int c{0}, h{0}, w{0};
  std::int64_t rs{0}, ps{0};
  float* data{nullptr};
  float At(int ch, int y, int x) const { return data[ch * ps + y * rs + x]; }
};

/// The epilogue that computes activation `op` (kNone for other ops).
inline kernels::Epilogue EpilogueFor(arch::Op op) {
  switch (op) {
    case arch::Op::kRelu:
      return kernels::Epilogue::kRelu;
    case arch::Op::kLeakyRelu:
      return kernels::Epilogue::kLeakyRelu;
    case arch::Op::kElu:
      return kernels::Epilogue::kElu;
    case arch::Op::kSigmoid:
      return kernels::Epilogue::kSigmoid;
    case arch::Op::kSoftplus:
      return kernels::Epilogue::kSoftplus;
    case arch::Op::kTanh:
      return kernels::Epilogue::kTanh;
    default:
      return kernels::Epilogue::kNone;
  }
}

enum class Kind { kConv, kAffine, kActivation, kPool, kConcat, kMotion };

/// One executable step, after BatchNorm folding and activation fusion.
struct Step {
  Kind kind{Kind::kConv};
  std::string name;
  std::vector<int> in;  ///< value ids
  int out{0};
  // conv
  int cin{0}, cout{0}, blocks{0};
  int kh{1}, kw{1}, sh{1}, sw{1}, ph{0}, pw{0}, dh{1}, dw{1};
  std::vector<float> weights;  ///< [cout][cin][kh][kw] until packed
  std::vector<float> bias;     ///< [cout]
  std::vector<float> packed;
  std::vector<float> packed_bias;
  kernels::Epilogue epilogue{kernels::Epilogue::kNone};
  // activation / affine / pool
  kernels::Epilogue activation{kernels::Epilogue::kNone};  ///< of an activation step
  float alpha{0.0f};  ///< leaky_relu slope or elu alpha, of the activation or the epilogue
  std::vector<float> scale, shift;
  bool max_pool{true};
  // conv with a pool fused in: the conv runs in bands of rows into per-thread
  // scratch and each band is pooled at once, so the full-size conv output
  // never reaches memory. `epilogue` applies before the pool, these after.
  bool pooled{false};
  int pool_k{1}, pool_s{1};
  bool pool_max{true};
  kernels::Epilogue pool_epilogue{kernels::Epilogue::kNone};
  float pool_alpha{0.0f};
  // FFT path (large stride-1 kernels): per-bin weight matrices, see fft_conv.h.
  bool fft{false};
  std::vector<float> fft_weights;
  // bf16 path (Options::precision "bf16"): whether this step's dot products
  // may run in bf16 (not the map pass's first conv: raw heights keep their
  // fp32 resolution), and its weights as bf16 pairs (kernels::ConvArgs),
  // made on first use by PackBf16.
  bool bf16{false};
  std::vector<std::uint32_t> packed_bf16;       ///< [block][ci / 2][tap][kBlock]
  std::vector<std::uint32_t> fft_weights_bf16;  ///< per bin [ci / 2][2 cout]
  /// Readers of the output value: steps and the section's outputs.
  int readers{0};
  /// A 1x1 fp32 conv whose sums start from its output image's values
  /// (ConvArgs::accumulate), which the caller fills: the edge head's trunk
  /// layer after its feature part was computed per cell (HeadSplit).
  bool accumulate{false};
};

/// Whether conv step `st`, whose output of `ow` columns keeps its input's
/// row stride `rs` (the wide layout), writes it through a scratch buffer
/// and copies it out with rows packed to `ow` (subsampled when strided): the
/// unused columns of the wide layout grow by kernel span - 1 at every layer
/// (22% of stride_net's fifth conv), and the next layer would compute them.
inline bool RepacksOutput(const Step& st, std::int64_t rs, std::int64_t ow) {
  return st.sh > 1 || st.sw > 1 || (rs - ow) * 16 > ow;
}

struct Section {
  std::vector<Step> steps;
  int num_values{0};
  std::vector<int> channels;  ///< per value
};

struct Workspace::Impl {
  using LargeBuffer = std::vector<float, LargePageAllocator<float>>;
  std::vector<LargeBuffer> buffers;
  std::vector<Image> images;
  std::vector<std::int64_t> taps;
  std::vector<std::int32_t> cells;  ///< an edge query chunk's feature cells
  std::vector<float> edge_rows;     ///< an edge query chunk's edges, in its order
  std::vector<std::int32_t> edge_cells, edge_keys, edge_order, row_first;  ///< an edge query's sort
  std::vector<std::int32_t> row_feature, col_feature;  ///< feature of each map cell, per axis
  std::vector<float> cell_sums;                        ///< HeadSplit::cell of every feature cell
  LargeBuffer scratch, scratch2;
  LargeBuffer fa, fb;  ///< FFT convolution stages (MBs each: huge pages)
  std::vector<std::vector<float>> fft_pack;
  std::vector<std::vector<float>> fft_tiles;  ///< per-thread tiles of the FFT's stages A and B
  std::vector<std::vector<float>> fft_back;   ///< per-thread tiles of its stages D and E
  std::vector<std::vector<float>> bands;  ///< per-thread rows of a conv fused with its pool
  std::vector<std::uint32_t> pairs;       ///< a bf16 conv's input as channel pairs
  std::vector<std::uint32_t> emitted[2];  ///< pairs a conv wrote for the next (alternating)
  std::vector<std::uint32_t> wide_pairs;  ///< those pairs at the conv's row stride, before a repack
  std::vector<std::vector<std::uint32_t>> fft_pairs;  ///< per-thread bf16 spectra of one bin
  std::vector<Impl> threads;  ///< per-thread spaces of a multi-threaded edge query
  FeatureMap crop;            ///< the features of one crop (UpdateFeatures)
  /// Where RunSection may write value `sink_value` as [c][h][w] floats
  /// (resized), when a conv that can write compact rows without slack makes
  /// it; `sink_written` says whether it did. The map pass's output goes
  /// straight into the caller's FeatureMap so.
  std::vector<float>* sink{nullptr};
  int sink_value{-1};
  bool sink_written{false};

  float* Buffer(int id, std::int64_t floats) {
    if (static_cast<int>(buffers.size()) <= id) buffers.resize(id + 1);
    if (static_cast<std::int64_t>(buffers[id].size()) < floats) buffers[id].assign(floats, 0.0f);
    return buffers[id].data();
  }
};

/// The edge head with its trunk layer split, for a batch with many edges
/// per feature cell: the trunk is a 1x1 conv of concat(feature, m) (feature
/// first), and its sums over the feature channels come first in every
/// output's multiply-adds. `cell` computes them once per cell of a feature
/// map (bias included, no epilogue); `head` is the head without the concat,
/// whose trunk step (`trunk`) reads m only and starts from those sums,
/// gathered per edge into its output value. The same bits as the whole head.
struct HeadSplit {
  bool on{false};
  Step cell;
  Section head;
  int trunk{-1};  ///< step index in `head`
};

struct CostModel::Impl {
  ModelInfo info;
  Section map;
  int map_input{0}, map_output{0};
  Section head;
  int head_feature{-1}, head_edges{-1};
  HeadSplit split;
  int out_time{0}, out_energy{0}, out_risk{0};
  bool risk_is_success{false};
  int rf{1}, stride{1}, offset{0};
  /// The steps' bf16 weights are made once, by the first CostModel that runs
  /// in bf16 (the fp32 ones stay: the first conv and every fallback use them).
  mutable std::once_flag bf16_packed;
};

/// The checks of a map before its map pass: heights given, at least the
/// receptive field, the model's resolution, and every height minus
/// `reference` finite (`reference` too). @throws InputError saying which.
void CheckMapInput(const CostModel::Impl& m, const MapView& map, float reference);

}  // namespace stride::inference
