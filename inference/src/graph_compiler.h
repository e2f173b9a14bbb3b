#pragma once

// The graph compiler: a parsed stride.arch (arch.h) and the file's tensors
// become executable sections (graph.h), with BatchNorm folded into the
// preceding convolution, activations fused into its epilogue and dropout
// removed; weights packed for the kernels; the work and memory of a run
// priced before anything runs.

#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "arch.h"
#include "graph.h"
#include "stride/inference/safetensors.h"

namespace stride::inference {

inline constexpr const char* kCheckPrefix = "stride.check.";

// Bound on a map-pass value's receptive field, feature stride and |offset|,
// in cells: 2^16 cells is 2.6 km at 4 cm, far past any map the planner uses
// (8 m = 200 cells), and keeps every product below in int64 and the results in
// int. Checked after every layer, so a hostile stack (four pools of stride
// 255: 255^4 > 2^31) is an error naming the layer, not an overflow.
constexpr std::int64_t kMaxWindow = std::int64_t{1} << 16;

struct Geometry {  // of a map-pass value: window of output index u = [offset + stride*u, +rf)
  std::int64_t stride{1}, rf{1}, offset{0};
};

/// Compiles the sections of one weights file; remembers which tensors it used.
class GraphCompiler {
 public:
  GraphCompiler(const SafetensorsFile& file, const std::string& what) : file_(file), what_(what) {}

  /// Tensor `node`.`param` of `shape`, finite floats. @throws InputError naming it.
  const StoredTensor& Tensor(const std::string& node, const std::string& param,
                             const std::vector<std::int64_t>& shape);

  /// Compiles one section; `values` maps graph names to value ids (inputs
  /// preset). `geometry` is null for the edge head. `outputs` are the
  /// section's graph outputs: each counts as a reader of its value, so no
  /// activation or BatchNorm is fused into a value the caller reads.
  /// @throws InputError naming the node.
  void Compile(const std::vector<arch::Node>& nodes, Section& s, std::map<std::string, int>& values,
               std::map<int, Geometry>* geometry, const std::string& section,
               const std::vector<std::string>& outputs);

  /// @throws InputError naming a tensor no node used.
  void CheckUnused() const;

 private:
  static Geometry CheckedGeometry(const Geometry& g, const std::string& where);
  void CheckZeroSum(const Step& step, const std::string& where) const;

  const SafetensorsFile& file_;
  std::string what_;
  std::set<std::string> used_;
};

/// Packs a conv step's weights for the kernels (and its FFT matrices when
/// `fft` allows and the step qualifies); drops the unpacked weights.
void Pack(Step& st, bool fft);

/// The edge head `head` (packed) with its trunk layer split (HeadSplit),
/// where its value `feature` is read only by a concat of (feature, m) whose
/// only reader is a 1x1 conv; else `on` is false.
HeadSplit SplitTrunk(const Section& head, int feature);

/// A packed conv step's weights as bf16 pairs (Step::packed_bf16, and
/// fft_weights_bf16 for an FFT step), rounded to nearest even.
void PackBf16(Step& st);

struct Cost {
  double flops{0.0};
  double bytes{0.0};
  std::string too_small;  ///< the first step whose output would be empty, if any
};

/// Work and memory of a map pass on a rows x cols map.
Cost MapPassCost(const CostModel::Impl& m, double rows, double cols);
/// Work and memory of the head on `edges` edges at once.
Cost HeadCost(const CostModel::Impl& m, double edges);
/// @throws InputError naming `what` if the graph asks for more than the caps.
void CheckWorkCaps(const CostModel::Impl& m, const std::string& what);
/// @throws InputError naming `what` if the reference check asks for more than the caps.
void CheckCheckCaps(const CostModel::Impl& m, double rows, double cols, double edges,
                    const std::string& what);

}  // namespace stride::inference
