#include "stride/planner/motion_cost.h"

#include <cmath>

#include "stride/core/error.h"
#include "stride/inference/cost_model.h"

namespace stride::planner {

ShortestPathCost::ShortestPathCost(double max_speed, double max_yaw_rate, double time_max)
    : max_speed_(max_speed), max_yaw_rate_(max_yaw_rate), time_max_(time_max) {
  if (!(max_speed > 0) || !(max_yaw_rate > 0) || !(time_max > 0))
    STRIDE_THROW_INPUT("shortest-path cost: speeds and time_max must be > 0");
}

void ShortestPathCost::Query(const float* edges, std::int64_t count, float* out) const {
  for (std::int64_t k = 0; k < count; ++k) {
    const float* e = edges + 6 * k;
    const double length = std::hypot(e[3] - e[0], e[4] - e[1]);
    const double turn = std::abs(inference::WrapAngle(e[5] - e[2]));
    out[3 * k] = static_cast<float>((length / max_speed_ + turn / max_yaw_rate_) / time_max_);
    out[3 * k + 1] = 0.0f;
    out[3 * k + 2] = 0.0f;
  }
}

struct LearnedMotionCost::Impl {
  inference::CostModel model;
  inference::FeatureMap features;
  bool ready{false};
};

LearnedMotionCost::LearnedMotionCost(const std::string& weights, int threads,
                                     const std::string& precision) {
  inference::CostModel::Options options;
  options.num_threads = threads;
  options.precision = precision;
  impl_ = std::make_unique<Impl>(Impl{inference::CostModel::Load(weights, options), {}, false});
}

LearnedMotionCost::~LearnedMotionCost() = default;

const inference::CostModel& LearnedMotionCost::model() const { return impl_->model; }
double LearnedMotionCost::resolution() const { return impl_->model.info().resolution; }
int LearnedMotionCost::patch_size() const { return impl_->model.info().patch_size; }

void LearnedMotionCost::CheckResolution(double resolution) const {
  const auto& info = impl_->model.info();
  if (std::abs(resolution - info.resolution) > 1e-9 * info.resolution)
    STRIDE_THROW_INPUT("map resolution " << resolution << " m differs from the " << info.resolution
                                         << " m the weights were trained for");
}

void LearnedMotionCost::SetMap(const terrain::HeightMap& map) {
  const auto& info = impl_->model.info();
  CheckResolution(map.resolution());
  if (map.rows() < info.patch_size || map.cols() < info.patch_size)
    STRIDE_THROW_INPUT("map of " << map.rows() << " x " << map.cols() << " cells is smaller than the cost network's "
                                 << info.patch_size << " x " << info.patch_size << "-cell receptive field");
  inference::MapView view;
  view.heights = map.elevation().data();
  view.rows = map.rows();
  view.cols = map.cols();
  view.resolution = map.resolution();
  // Queries come relative to the map origin (MotionCost::Query).
  view.origin_x = 0.0;
  view.origin_y = 0.0;
  impl_->features = impl_->model.ComputeMapFeatures(view);
  impl_->ready = true;
}

void LearnedMotionCost::Query(const float* edges, std::int64_t count, float* out) const {
  STRIDE_CHECK_MSG(impl_->ready, "LearnedMotionCost::Query before SetMap");
  impl_->model.QueryEdges(impl_->features, edges, count, out, /*normalized=*/true);
}

}  // namespace stride::planner
