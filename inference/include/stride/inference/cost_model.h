#pragma once

// CostModel: the learned motion cost (DESIGN.md, "Cost network"), served
// from a safetensors weights file whose metadata holds the layer graph.
//
// Two entry points:
//  - the map pass: the CNN once over a whole height map, fully
//    convolutionally, giving a FeatureMap;
//  - the edge head: for a batch of edges (start x, y, yaw, goal x, y, yaw in
//    the map frame) the feature at the start plus 10 motion features ->
//    time (s), energy (J) and risk in [0, 1].
//
// Feature window (the contract with datagen's patches): feature (u, v) of a
// map pass is exactly the CNN applied to the window of `patch_size` x
// `patch_size` cells whose first cell is (offset + stride * u, offset +
// stride * v) of the map (offset is 0 for unpadded networks). A start at map
// position (x, y) uses the feature whose window centre is nearest to the
// start's cell i = floor((x - origin.x) / resolution + 1/2), ties towards the
// lower index:  u = ceil((i - offset - (patch_size - 1) / 2) / stride - 1/2)
// (likewise v from y), clamped to the feature grid. FeatureIndex() computes
// it; it is the rule of terrain's FeatureWindowAt (datagen's patches).
//
// Thread safety: a loaded CostModel is immutable; any number of threads may
// call its const methods at once (each with its own Workspace, or none).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "stride/core/angle.h"
#include "stride/inference/safetensors.h"

namespace stride::inference {

namespace kernels {
struct KernelTable;  // the compute kernels chosen for this CPU (internal)
}

/// A height map as the map pass sees it: row-major float32, rows along +x,
/// cell (i, j) centred at (origin_x + i * resolution, origin_y + j * resolution).
struct MapView {
  const float* heights{nullptr};
  int rows{0};
  int cols{0};
  double resolution{0.0};  ///< m per cell; must match the model's
  double origin_x{0.0};    ///< m
  double origin_y{0.0};    ///< m
};

/// The output of a map pass: `channels` planes of rows x cols features, plus
/// the geometry that maps a start position to its feature.
struct FeatureMap {
  int channels{0};
  int rows{0};
  int cols{0};
  std::vector<float> values;  ///< [channels][rows][cols]
  double resolution{0.0};     ///< of the input map, m
  double origin_x{0.0};
  double origin_y{0.0};
  int stride{1};  ///< input cells per feature
  int offset{0};  ///< first input cell of feature 0's window
  int window{1};  ///< receptive field (patch size), cells
  float At(int c, int u, int v) const {
    return values[(static_cast<std::size_t>(c) * rows + u) * cols + v];
  }
};

/// A rectangle of map cells: rows [row0, row0 + rows) x cols [col0, col0 + cols).
struct CellRect {
  int row0{0};
  int col0{0};
  int rows{0};
  int cols{0};
};

/// What a weights file declares (stride.input, stride.normalization, ...).
struct ModelInfo {
  std::string arch;        ///< architecture name ("artplanner", ...)
  double resolution{0.0};  ///< m per cell the network was trained at
  int patch_size{0};       ///< receptive field, cells
  int feature_stride{1};
  std::string heights;  ///< input convention: "raw" or "relative"
  /// What a caller subtracts from a whole map before its map pass
  /// (stride.input "reference"; "none" where a file does not say):
  /// "map_median", the lower median of its known cells
  /// (CostModel::ReferenceHeight), which raw-height networks need so that a
  /// map at any altitude looks like what they were trained on, or "none".
  /// The map pass itself is the network's function of the heights it is given.
  std::string reference{"none"};
  double time_max{1.0};    ///< s: time = network output * time_max
  double energy_max{1.0};  ///< J
  int feature_channels{0};
  std::int64_t parameters{0};   ///< stored float parameters (BatchNorm included)
  std::string isa;              ///< kernels in use: generic, avx2 or avx512
  std::string precision;        ///< dot products in use: "fp32" or "bf16"
  std::string precision_note;   ///< the precision choice in words (why bf16 fell back)
  double check_max_error{0.0};  ///< max abs error of the load-time reference check
};

/// Reusable scratch memory of one caller; with one per thread, repeated
/// queries allocate nothing once it has grown to the largest map and batch.
/// A call given no Workspace uses one kept per thread (so a loop of
/// single-edge queries allocates nothing either).
class Workspace {
 public:
  Workspace();
  ~Workspace();
  Workspace(Workspace&&) noexcept;
  Workspace& operator=(Workspace&&) noexcept;
  struct Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

class CostModel {
 public:
  struct Options {
    /// Threads used by one call (map pass and edge head). 1..256; more threads
    /// than cores only adds overhead.
    int num_threads{1};
    /// Kernel instruction set: "" (STRIDE_INFERENCE_ISA if set, else the widest
    /// this CPU has), "generic", "avx2" or "avx512". Forcing one is for tests.
    std::string isa;
    /// Run large stride-1 kernels (9x9 and up, e.g. ArtPlanner's 15x15) as
    /// tiled FFT convolutions: ~9x fewer operations, same results within
    /// float rounding. Decided at load (WithOptions keeps the loaded choice).
    bool fft_convolution{true};
    /// Dot products of the map pass's convolutions: "fp32" (the reference,
    /// within 1e-4 of PyTorch) or "bf16": operands rounded to bf16 (nearest
    /// even), accumulated in fp32, ~2x faster map pass where the CPU has
    /// AVX512-BF16, within 1e-2 of fp32 (risk absolute, time and energy
    /// relative). The first conv (raw heights) and the head stay fp32. Where
    /// the CPU, the OS or the kernels chosen by `isa` lack bf16 dot products,
    /// "bf16" runs fp32 and info().precision_note says why.
    std::string precision{"fp32"};
    /// Check the stored reference input/output at load (a mismatch is an
    /// error). Off only for tools that inspect broken files.
    bool verify_reference{true};
    /// @throws InputError naming the bad field.
    void Validate() const;
  };

  /// Loads a weights file. @throws InputError naming the file and what is
  /// wrong: malformed safetensors, missing/invalid metadata, unknown layer,
  /// missing, unused or mis-shaped tensor, reference-check mismatch.
  static CostModel Load(const std::string& path, const Options& options);
  static CostModel Load(const std::string& path) { return Load(path, Options{}); }
  /// Same from an already parsed file; `what` names it in messages.
  static CostModel FromFile(const SafetensorsFile& file, const std::string& what,
                            const Options& options);

  const ModelInfo& info() const;

  /// The height a caller subtracts from a whole map before its map pass:
  /// the lower median of its finite cells (element (n - 1) / 2 in order)
  /// where info().reference is "map_median" or the network is relative (it
  /// ignores an offset; taking one off keeps float32 precision at altitude),
  /// else 0.
  float ReferenceHeight(const MapView& map) const;

  /// The map pass of a whole map as a planner or `stride infer` runs it:
  /// ReferenceHeight(map) subtracted from every cell, then ComputeFeatures.
  /// The same features for the map shifted by any height (up to float
  /// rounding) where the file declares a reference. @throws as ComputeFeatures.
  FeatureMap ComputeMapFeatures(const MapView& map, Workspace* workspace = nullptr) const;
  /// The same with an explicit `reference` (m, finite) subtracted from every
  /// cell instead of ReferenceHeight(map): a replanner holds one reference
  /// over a sequence of maps so that UpdateFeatures can reuse features.
  /// @throws as ComputeFeatures, or InputError if `reference` is not finite.
  FeatureMap ComputeMapFeatures(const MapView& map, float reference,
                                Workspace* workspace = nullptr) const;

  /// The map pass of a scrolled, partly changed map, reusing the features of
  /// the previous map: a replanner's robot-centred map moves by a few cells
  /// per update and gets new sensor data in places, and a feature needs
  /// recomputing only where its window changed.
  ///
  /// On entry `*features` holds ComputeMapFeatures(previous, reference) of
  /// the previous map (same model, same `reference`, same rows x cols and
  /// resolution as `map`). The new map's cell (i, j) shows the ground of the
  /// previous map's cell (i + shift_rows, j + shift_cols): a map whose origin
  /// moved by +shift_rows * resolution along x (the robot walked towards +x)
  /// has a positive shift_rows. `changed` lists rectangles of the NEW map
  /// whose heights differ from the previous map's at the same ground (cells
  /// that are new ground, outside the previous map, need not be listed);
  /// empty rectangles are ignored.
  ///
  /// On return `*features` is ComputeMapFeatures(map, reference), origin
  /// from `map`: features whose window lies wholly inside the previous map
  /// and meets no changed rectangle are moved within `features->values`
  /// (never reallocated); the others are recomputed by map passes on crops
  /// of `map` that cover them (rectangles merged while one crop costs no
  /// more than two), each crop starting on a multiple of the feature stride
  /// so that its features are exactly the whole map's, and pasted. Crops
  /// run one after another, each on Options::num_threads threads.
  /// Everything is recomputed (one whole map pass) when nothing can be
  /// reused: a shift that is not a multiple of the feature stride (no new
  /// window is an old one) or as large as the map,
  /// `*features` of another size, resolution or model (channels, stride,
  /// window), a padded network (its border features depend on where the map
  /// ends), or crops that would cost as much as the whole pass.
  ///
  /// The result equals ComputeMapFeatures(map, reference) bit for bit where
  /// the network runs direct convolutions. An FFT convolution
  /// (Options::fft_convolution: kernels of 9x9 and up, e.g. ArtPlanner's
  /// 15x15) tiles a crop from the crop's own corner, so its rounding differs
  /// from the whole map's there: same values within float rounding (tested
  /// to 1e-5 of the features' RMS).
  ///
  /// That `*features` comes from this model and from a map that relates to
  /// `map` as described is the caller's promise; only its shape is checked.
  /// @throws InputError naming the argument: `features` null, a rectangle of
  /// `changed` with a negative size or outside the map, `reference` not
  /// finite; or as ComputeFeatures for a bad map.
  void UpdateFeatures(const MapView& map, float reference, int shift_rows, int shift_cols,
                      const std::vector<CellRect>& changed, FeatureMap* features,
                      Workspace* workspace = nullptr) const;

  /// The map pass. @throws InputError if the map is smaller than the patch,
  /// holds NaN/inf (inpaint first), or its resolution differs from the model's.
  FeatureMap ComputeFeatures(const MapView& map, Workspace* workspace = nullptr) const;
  /// Same into `features`, reusing its memory (no allocation once it and the
  /// workspace have grown to the map's size).
  void ComputeFeatures(const MapView& map, FeatureMap* features, Workspace* workspace) const;

  /// The CNN on one patch_size x patch_size patch (row-major): its feature.
  std::vector<float> PatchFeature(const float* patch, Workspace* workspace = nullptr) const;

  /// The feature index (u, v) of a start position (see the file comment).
  std::pair<int, int> FeatureIndex(const FeatureMap& features, double x, double y) const;

  /// Edge head on `count` edges ([count x 6] row-major: start x, y, yaw, goal
  /// x, y, yaw). Writes [count x 3]: time (s), energy (J), risk.
  /// `normalized` writes time / time_max and energy / energy_max instead.
  /// @throws InputError if features come from another model or an edge is not finite.
  void QueryEdges(const FeatureMap& features, const float* edges, std::int64_t count, float* out,
                  bool normalized = false, Workspace* workspace = nullptr) const;
  std::vector<float> QueryEdges(const FeatureMap& features, const std::vector<float>& edges,
                                bool normalized = false) const;

  /// Same model, other options (threads, ISA); shares the weights.
  CostModel WithOptions(const Options& options) const;

  struct Impl;

 private:
  explicit CostModel(std::shared_ptr<const Impl> impl, Options options);
  /// The one map pass behind the public ones: the network on the cells of
  /// `crop` (inside the map, at least the receptive field; the map already
  /// checked) minus `reference`, into `features` (origin at the crop's first cell).
  void MapPass(const MapView& map, float reference, const CellRect& crop, FeatureMap* features,
               Workspace* workspace) const;
  std::shared_ptr<const Impl> impl_;
  Options options_;
  ModelInfo info_;
  const kernels::KernelTable* kernels_{nullptr};  ///< chosen once, at construction
  bool bf16_{false};                              ///< bf16 dot products in use
};

/// The 10 motion features of ArtPlanner's network from one edge (map frame):
/// dx, dy, distance, atan2(dy, dx), wrapped yaw change, its cos and sin, start
/// yaw, its cos and sin. Computed in double.
void MotionFeatures(const float edge[6], double out[10]) noexcept;

/// Checks that an array of edges has the shape [B, 6] (start x, y, yaw, goal
/// x, y, yaw); `what` names it in the message (a file, an argument).
/// @throws InputError otherwise.
void CheckEdgeShape(const std::vector<std::size_t>& shape, const std::string& what);

using ::stride::WrapAngle;  // (-pi, pi], as the motion features wrap the yaw change

}  // namespace stride::inference
