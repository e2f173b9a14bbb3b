// Issue 14, item 4: a map's altitude is not its difficulty. The planner
// gives the same path on a map shifted by +100 m, with a relative-height
// network (the shipped stride_net: zero-sum first convolution) and with a
// raw-height one (ArtPlanner's architecture), whose weights declare the
// reference the map pass subtracts first (stride.input "reference").

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "stride/inference/cost_model.h"
#include "stride/planner/plan_query.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::planner {
namespace {

namespace fs = std::filesystem;

// ArtPlanner's light architecture, random weights, exported as train.py
// would (raw heights, reference map_median).
std::string RawWeights(const fs::path& dir) {
  const fs::path out = dir / "artplanner_light.safetensors";
  const std::string cmd = std::string(STRIDE_PYTHON) + " " + STRIDE_SOURCE_DIR +
                          "/weights/export.py --arch artplanner_light --random --seed 5 --out " +
                          out.string() + " > /dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  return out.string();
}

TEST(HeightOffset, APlanOnAMapShiftedBy100MIsTheSamePath) {
  const fs::path dir = fs::path(STRIDE_BINARY_DIR) / "height_offset_test";
  fs::create_directories(dir);
  // The graph path without refinement (its poses are the vertices'), and with it.
  const std::string graph = (dir / "graph.yaml").string(),
                    refined = (dir / "refined.yaml").string();
  // No risk pruning: random weights may rate any edge risky, and what is
  // compared is the path at two heights, not whether there is one.
  const std::string common =
      "planner:\n  sampling:\n    max_vertices: 1500\n    max_time: 600\n  time_budget:\n    base: "
      "600\n"
      "  cost:\n    risk_threshold: 1.0\n";
  std::ofstream(graph) << common << "  refinement:\n    enabled: false\n";
  std::ofstream(refined) << common;
  const std::string raw = RawWeights(dir);
  EXPECT_EQ(inference::CostModel::Load(raw).info().reference, "map_median");
  EXPECT_EQ(inference::CostModel::Load(raw).info().heights, "raw");

  terrain::TerrainOptions t;
  t.size = {6.0, 6.0};
  const terrain::HeightMap map = terrain::GenerateTerrain(t, terrain::TerrainType::kSteps, 0.3, 4);
  terrain::HeightMap high = map;
  high.elevation().array() += 100.0f;
  for (const std::string& weights :
       {std::string(STRIDE_SOURCE_DIR) + "/weights/motion_cost.safetensors", raw}) {
    PlanQuery q;
    q.weights = weights;
    q.robot = STRIDE_SOURCE_DIR "/configs/robots/anymal_c.yaml";
    q.config = graph;
    q.seed = 3;
    q.threads = 1;
    q.start = {-2.0, -1.5, 0.0};
    q.goals = {{2.0, 1.5, 0.5}};
    const PlanAnswer a = RunPlanQuery(map, q), b = RunPlanQuery(high, q);
    ASSERT_EQ(a.result.status, PlanStatus::kSuccess) << weights << ": " << a.result.reason;
    ASSERT_EQ(b.result.status, PlanStatus::kSuccess) << weights << ": " << b.result.reason;
    ASSERT_EQ(a.result.path.size(), b.result.path.size()) << weights;
    for (std::size_t k = 0; k < a.result.path.size(); ++k) {
      const Pose3 &p = a.result.path[k], &r = b.result.path[k];
      EXPECT_NEAR(p.position.x(), r.position.x(), 1e-4) << weights << " pose " << k;
      EXPECT_NEAR(p.position.y(), r.position.y(), 1e-4) << weights << " pose " << k;
      EXPECT_NEAR(r.position.z() - p.position.z(), 100.0, 1e-3) << weights << " pose " << k;
      EXPECT_NEAR(p.yaw, r.yaw, 1e-4) << weights << " pose " << k;
    }
    EXPECT_NEAR(a.result.cost, b.result.cost, 1e-4 * std::max(1.0, a.result.cost)) << weights;
    // Refined, the same route and cost: float32 heights at 100 m lie 8 um
    // apart, and that much moves Ceres's poses along the cost's flat
    // directions (yaw on a straight stretch); 30 iterations through a
    // float32 cost amplify it to ~1% of the cost (13.48 and 13.56 here), as
    // a 1e-10 m shift of the origin does (Planner.ShiftedOrigin...).
    q.config = refined;
    const PlanAnswer c = RunPlanQuery(map, q), d = RunPlanQuery(high, q);
    ASSERT_EQ(c.result.status, PlanStatus::kSuccess) << weights;
    ASSERT_EQ(d.result.status, PlanStatus::kSuccess) << weights;
    EXPECT_NEAR(c.result.cost_before_refinement, d.result.cost_before_refinement,
                1e-4 * std::max(1.0, c.result.cost_before_refinement))
        << weights;
    EXPECT_NEAR(c.result.cost, d.result.cost, 2e-2 * std::max(1.0, c.result.cost)) << weights;
  }
  // Without the reference the raw network sees the altitude: its costs on
  // the shifted map differ (the test above would not hold by accident).
  const inference::CostModel m = inference::CostModel::Load(raw);
  const inference::MapView low{map.elevation().data(), map.rows(), map.cols(),
                               map.resolution(),       0,          0},
      up{high.elevation().data(), high.rows(), high.cols(), high.resolution(), 0, 0};
  const float edge[6] = {3.0f, 3.0f, 0.0f, 3.3f, 3.1f, 0.2f};
  float out_low[3], out_up[3], pure_up[3];
  m.QueryEdges(m.ComputeMapFeatures(low), edge, 1, out_low, true);
  m.QueryEdges(m.ComputeMapFeatures(up), edge, 1, out_up, true);
  m.QueryEdges(m.ComputeFeatures(up), edge, 1, pure_up, true);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(out_low[c], out_up[c], 1e-4) << c;
  EXPECT_GT(std::abs(pure_up[0] - out_low[0]) + std::abs(pure_up[1] - out_low[1]) +
                std::abs(pure_up[2] - out_low[2]),
            1e-3);
}

}  // namespace
}  // namespace stride::planner
