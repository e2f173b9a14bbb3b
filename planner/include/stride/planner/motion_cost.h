#pragma once

// The planner's view of the learned motion cost: a narrow interface (as OMPL
// planners see a cost), so the planner never touches the inference engine's
// types, and tests can plan with any implementation.

#include <cstdint>
#include <memory>
#include <string>

#include "stride/terrain/height_map.h"

namespace stride::inference {
class CostModel;
}

namespace stride::planner {

class MotionCost {
 public:
  virtual ~MotionCost() = default;
  /// Prepares queries on `map` (the processed map: no unknown cells), e.g.
  /// runs the cost network's map pass. @throws InputError if the map does not
  /// suit the cost (resolution, size).
  virtual void SetMap(const terrain::HeightMap& map) = 0;
  /// Called before any map processing, so a map the cost cannot serve fails
  /// at once. @throws InputError if `resolution` (m per cell) does not suit.
  virtual void CheckResolution(double /*resolution*/) const {}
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
  LearnedMotionCost(const std::string& weights, int threads,
                    const std::string& precision = "fp32");
  ~LearnedMotionCost() override;
  void SetMap(const terrain::HeightMap& map) override;
  /// @throws InputError unless `resolution` is the one the weights were trained at.
  void CheckResolution(double resolution) const override;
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
