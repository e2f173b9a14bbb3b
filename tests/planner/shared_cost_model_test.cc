// Planners on two threads sharing one loaded cost network: the engine's
// promise (cost_model.h, "Thread safety": a loaded CostModel is immutable) as
// a robot uses it, one network serving several planning threads, each with
// its own map features. Run under ThreadSanitizer by scripts/sanitize.sh tsan.

#include <gtest/gtest.h>

#include <thread>

#include "stride/core/robot.h"
#include "stride/inference/cost_model.h"
#include "stride/planner/motion_cost.h"
#include "stride/planner/planner.h"

namespace stride::planner {
namespace {

using terrain::HeightMap;

// A MotionCost over a network it does not own: the map pass's features are
// its own, the weights are shared.
class SharedNetworkCost : public MotionCost {
 public:
  explicit SharedNetworkCost(const inference::CostModel& model) : model_(model) {}
  void SetMap(const HeightMap& map) override {
    // Queries come relative to the map origin (MotionCost::Query).
    features_ = model_.ComputeFeatures(
        {map.elevation().data(), map.rows(), map.cols(), map.resolution(), 0.0, 0.0});
  }
  void Query(const float* edges, std::int64_t count, float* out) const override {
    model_.QueryEdges(features_, edges, count, out, /*normalized=*/true);
  }

 private:
  const inference::CostModel& model_;
  inference::FeatureMap features_;
};

// Flat ground with a low wall across the middle, a gap in it at y > 1.
HeightMap WallMap() {
  HeightMap m(160, 160, 0.04, {-3.18, -3.18}, 0.0f);
  for (int i = 78; i < 82; ++i)
    for (int j = 0; j < 110; ++j) m.elevation()(i, j) = 0.6f;
  m.AddLayer("steppable", 1.0f);
  return m;
}

TEST(PlannerThreads, TwoPlannersShareOneCostModelFromTwoThreads) {
  const RobotDescription robot = LoadRobot(STRIDE_SOURCE_DIR "/configs/robots/anymal_c.yaml");
  inference::CostModel::Options mo;
  mo.num_threads = 2;  // each call of the engine uses its pool as well
  const inference::CostModel model =
      inference::CostModel::Load(STRIDE_SOURCE_DIR "/weights/motion_cost.safetensors", mo);
  PlannerOptions o;
  o.sampling.max_vertices = 800;
  o.sampling.max_edges = 12000;
  o.sampling.seed = 5;
  // Limits, never the clock, end sampling and the refinement: the two
  // threads share the cores, and under a sanitizer a 1 s budget would run
  // out in one run and not the other.
  o.sampling.max_time = 600.0;
  o.time_budget.base = 600.0;
  const HeightMap map = WallMap();
  const Pose2D starts[2] = {{-2.2, -1.5, 0.0}, {-2.2, 2.0, 0.0}};
  const Pose2D goals[2] = {{2.2, 1.5, 0.0}, {2.2, -2.0, 0.5}};

  auto plan = [&](int k) {
    SharedNetworkCost cost(model);
    Planner planner(robot, cost, o);
    return planner.Plan(map, starts[k], goals[k]);
  };
  PlanResult alone[2] = {plan(0), plan(1)};
  PlanResult together[2];
  std::thread a([&] { together[0] = plan(0); });
  std::thread b([&] { together[1] = plan(1); });
  a.join();
  b.join();
  for (int k = 0; k < 2; ++k) {
    ASSERT_EQ(alone[k].status, PlanStatus::kSuccess) << k;
    EXPECT_EQ(together[k].status, alone[k].status) << k;
    EXPECT_EQ(together[k].cost, alone[k].cost) << k;
    ASSERT_EQ(together[k].path.size(), alone[k].path.size()) << k;
    for (std::size_t i = 0; i < alone[k].path.size(); ++i)
      EXPECT_EQ(together[k].path[i].position, alone[k].path[i].position) << k << " pose " << i;
  }
}

}  // namespace
}  // namespace stride::planner
