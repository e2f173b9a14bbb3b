// Loads the shipped cost network, asks it for the cost of a few edges on a
// generated terrain, then plans across that terrain with the same weights.
//   plan_example [DATA_DIR]   (default: the installed share/stride)

#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "stride/core/error.h"
#include "stride/core/robot.h"
#include "stride/inference/cost_model.h"
#include "stride/planner/motion_cost.h"
#include "stride/planner/planner.h"
#include "stride/terrain/terrain_generator.h"

int main(int argc, char** argv) {
  const std::string data = argc > 1 ? argv[1] : STRIDE_DATA_DIR;
  const std::string weights = data + "/weights/motion_cost.safetensors";
  try {
    using namespace stride;
    // An 8 m x 8 m map of steps at 4 cm.
    const terrain::HeightMap map = terrain::GenerateTerrain(
        terrain::TerrainOptions{}, terrain::TerrainType::kSteps, 0.3, /*seed=*/1);

    // The engine alone: one map pass, then a batch of edges.
    const inference::CostModel model = inference::CostModel::Load(weights);
    const inference::FeatureMap features = model.ComputeFeatures(
        {map.elevation().data(), map.rows(), map.cols(), map.resolution(), map.origin().x(),
         map.origin().y()});
    const std::vector<float> edges = {
        0.0f, 0.0f, 0.0f, 0.4f, 0.0f, 0.0f,    // 0.4 m straight ahead
        0.0f, 0.0f, 0.0f, 0.0f, 0.4f, 1.57f,   // 0.4 m to the left, turning
        0.0f, 0.0f, 0.0f, -0.3f, 0.0f, 0.0f};  // 0.3 m backwards
    const std::vector<float> costs = model.QueryEdges(features, edges);
    std::printf("%s (%s): %d x %d map\n", model.info().arch.c_str(), model.info().isa.c_str(),
                map.rows(), map.cols());
    for (std::size_t e = 0; e < costs.size() / 3; ++e)
      std::printf("  edge %zu: time %.2f s, energy %.1f J, risk %.3f\n", e, costs[3 * e],
                  costs[3 * e + 1], costs[3 * e + 2]);

    // The planner with the same network.
    const RobotDescription robot = LoadRobot(data + "/configs/robots/anymal_c.yaml");
    planner::LearnedMotionCost cost(weights, /*threads=*/2);
    planner::Planner planner(robot, cost, planner::PlannerOptions{});
    const planner::PlanResult plan = planner.Plan(map, {-3.0, -3.0, 0.0}, {3.0, 3.0, 0.0});
    std::printf("plan: %s, %zu poses, cost %.3f, max risk %.2f, %d vertices, %.2f s\n",
                planner::PlanStatusName(plan.status), plan.path.size(), plan.cost, plan.max_risk,
                plan.stats.vertices, plan.stats.total_s);
    return plan.status == planner::PlanStatus::kSuccess ? 0 : 1;
  } catch (const stride::InputError& e) {
    std::fprintf(stderr, "plan_example: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "plan_example: internal error: %s\n", e.what());
    return 1;
  }
}
