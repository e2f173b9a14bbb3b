#pragma once

// The planner's view of the learned motion cost: a narrow interface (as OMPL
// planners see a cost), so the planner never touches the inference engine's
// types, and tests can plan with any implementation.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "stride/terrain/height_map.h"

namespace stride::inference {
class CostModel;
}

namespace stride::planner {

/// A rectangle of map cells: rows [row0, row0 + rows) x cols [col0, col0 + cols).
/// (The planner's own type, so its API needs no inference header.)
struct CellRect {
  int row0{0};
  int col0{0};
  int rows{0};
  int cols{0};
};

class MotionCost {
 public:
  virtual ~MotionCost() = default;
  /// Prepares queries on `map` (the processed map: no unknown cells), e.g.
  /// runs the cost network's map pass. @throws InputError if the map does not
  /// suit the cost (resolution, size).
  virtual void SetMap(const terrain::HeightMap& map) = 0;
  /// Prepares queries on `map`, the successor of the map of the last SetMap
  /// or UpdateMap on a robot-centred map that scrolls: of the same size and
  /// resolution, its cell (i, j) shows the ground of the previous map's cell
  /// (i + shift_rows, j + shift_cols) (the origin moved by +shift_rows *
  /// resolution along x), and `changed` lists its rectangles whose heights
  /// differ from the previous map's on the same ground (new ground outside
  /// the previous map need not be listed). An implementation may reuse work
  /// on the unchanged overlap; queries then answer as after SetMap(map), up
  /// to float rounding. The default is SetMap(map).
  /// @throws InputError as SetMap, or for a rectangle of `changed` that is
  /// not inside the map (a negative size included).
  virtual void UpdateMap(const terrain::HeightMap& map, int shift_rows, int shift_cols,
                         const std::vector<CellRect>& changed);
  /// Called before any map processing, so a map the cost cannot serve fails
  /// at once. @throws InputError if `resolution` (m per cell) does not suit.
  virtual void CheckResolution(double /*resolution*/) const {}
  /// The resolution (m per cell) the cost serves, which the planner resamples
  /// other maps to; 0: any.
  virtual double Resolution() const { return 0.0; }
  /// m: an edge's answer depends on the map only within this distance of
  /// its start position, so after UpdateMap an edge that starts farther from
  /// every changed cell (new ground included) answers as before, and a
  /// replanning planner keeps it. Infinity (the default): on the whole map.
  virtual double InfluenceRadius() const;
  /// [count x 6] edges (start x, y, yaw, goal x, y, yaw; map frame, x and y
  /// relative to the origin of the map given to SetMap, so float32 keeps
  /// sub-millimetre steps on UTM-frame maps) to
  /// [count x 3]: time and energy normalised by the training maxima, risk.
  virtual void Query(const float* edges, std::int64_t count, float* out) const = 0;
};

/// The paper's "No Motion Cost" baseline: time is the planar length plus the
/// turn at the robot's top speeds (normalised by `time_max`), no energy, no
/// risk. The planner with it returns the shortest valid path.
class ShortestPathCost : public MotionCost {
 public:
  ShortestPathCost(double max_speed, double max_yaw_rate, double time_max);
  void SetMap(const terrain::HeightMap&) override {}
  void Query(const float* edges, std::int64_t count, float* out) const override;
  double InfluenceRadius() const override { return 0.0; }  // the map plays no part

 private:
  double max_speed_, max_yaw_rate_, time_max_;
};

/// The learned cost of a stride weights file, through the C++ inference engine.
class LearnedMotionCost : public MotionCost {
 public:
  /// @param threads  threads of the map pass and edge head
  /// @throws InputError if the weights file is bad.
  /// @param precision  dot products of the network: "fp32" or "bf16"
  ///                   (inference::CostModel::Options::precision; bf16 falls
  ///                   back to fp32 where the CPU lacks it)
  LearnedMotionCost(const std::string& weights, int threads, const std::string& precision = "fp32");
  ~LearnedMotionCost() override;
  /// Runs the whole map pass and holds its reference height
  /// (inference::CostModel::ReferenceHeight) for later UpdateMap calls.
  void SetMap(const terrain::HeightMap& map) override;
  /// Moves the features of the previous map and recomputes only those whose
  /// window changed (inference::CostModel::UpdateFeatures); before any
  /// SetMap, or for a map of another size, a whole SetMap. What is
  /// subtracted from the heights first (the reference):
  ///  - a network of relative heights (info().heights "relative": it ignores
  ///    a constant, the reference only keeps float32 precision at altitude)
  ///    keeps the reference of the last SetMap, so the kept features stay
  ///    valid; the costs equal SetMap(map)'s up to float rounding;
  ///  - a network of raw heights whose file asks for the map's median
  ///    (info().reference "map_median") sees heights relative to it, so a
  ///    map whose median differs from the held one gets a whole SetMap (on a
  ///    scrolling map of rough terrain, most updates), else the incremental
  ///    pass with the same reference: the costs of SetMap(map);
  ///  - a raw network without a reference subtracts nothing: incremental.
  /// Incremental costs equal SetMap's bit for bit where the network runs
  /// direct convolutions, within float rounding where it runs FFT ones
  /// (ArtPlanner's 15x15 layer). @throws InputError as SetMap, or for a
  /// rectangle of `changed` outside the map.
  void UpdateMap(const terrain::HeightMap& map, int shift_rows, int shift_cols,
                 const std::vector<CellRect>& changed) override;
  /// @throws InputError unless `resolution` is the one the weights were trained at.
  void CheckResolution(double resolution) const override;
  double Resolution() const override { return resolution(); }
  /// The feature window of a start: half the receptive field plus a feature
  /// stride (the nearest feature's window), and a cell for rounding.
  double InfluenceRadius() const override;
  void Query(const float* edges, std::int64_t count, float* out) const override;
  const inference::CostModel& model() const;
  /// m per cell the network was trained at.
  double resolution() const;
  /// Receptive field, cells.
  int patch_size() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace stride::planner
