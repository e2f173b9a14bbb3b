#include "stride/planner/motion_cost.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "stride/core/error.h"
#include "stride/inference/cost_model.h"

namespace stride::planner {

namespace {

// @throws InputError naming the first rectangle of `changed` that is not inside `map`.
void CheckChanged(const terrain::HeightMap& map, const std::vector<CellRect>& changed) {
  for (std::size_t k = 0; k < changed.size(); ++k) {
    const CellRect& r = changed[k];
    if (r.rows < 0 || r.cols < 0 || r.row0 < 0 || r.col0 < 0 ||
        std::int64_t{r.row0} + r.rows > map.rows() || std::int64_t{r.col0} + r.cols > map.cols())
      STRIDE_THROW_INPUT("map update: changed rectangle "
                         << k << " (" << r.rows << " x " << r.cols << " cells at " << r.row0 << ", "
                         << r.col0 << ") is not inside the " << map.rows() << " x " << map.cols()
                         << " map");
  }
}

}  // namespace

void MotionCost::UpdateMap(const terrain::HeightMap& map, int /*shift_rows*/, int /*shift_cols*/,
                           const std::vector<CellRect>& changed) {
  CheckChanged(map, changed);
  SetMap(map);
}

ShortestPathCost::ShortestPathCost(double max_speed, double max_yaw_rate, double time_max)
    : max_speed_(max_speed), max_yaw_rate_(max_yaw_rate), time_max_(time_max) {
  if (!(max_speed > 0) || !(max_yaw_rate > 0) || !(time_max > 0))
    STRIDE_THROW_INPUT("shortest-path cost: speeds and time_max must be > 0");
}

double MotionCost::InfluenceRadius() const { return std::numeric_limits<double>::infinity(); }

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
  explicit Impl(inference::CostModel loaded) : model(std::move(loaded)) {}
  inference::CostModel model;
  inference::FeatureMap features;
  bool ready{false};
  float reference{0.0f};           ///< subtracted from the heights of the map of `features`
  int rows{0}, cols{0};            ///< of that map
  inference::Workspace workspace;  ///< of the map passes (SetMap and UpdateMap)
};

LearnedMotionCost::LearnedMotionCost(const std::string& weights, int threads,
                                     const std::string& precision) {
  inference::CostModel::Options options;
  options.num_threads = threads;
  options.precision = precision;
  impl_ = std::make_unique<Impl>(inference::CostModel::Load(weights, options));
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

namespace {

// The map as the engine sees it; queries come relative to the map origin
// (MotionCost::Query).
inference::MapView ViewOf(const terrain::HeightMap& map) {
  inference::MapView view;
  view.heights = map.elevation().data();
  view.rows = map.rows();
  view.cols = map.cols();
  view.resolution = map.resolution();
  view.origin_x = 0.0;
  view.origin_y = 0.0;
  return view;
}

}  // namespace

void LearnedMotionCost::SetMap(const terrain::HeightMap& map) {
  const auto& info = impl_->model.info();
  CheckResolution(map.resolution());
  if (map.rows() < info.patch_size || map.cols() < info.patch_size)
    STRIDE_THROW_INPUT("map of " << map.rows() << " x " << map.cols()
                                 << " cells is smaller than the cost network's " << info.patch_size
                                 << " x " << info.patch_size << "-cell receptive field");
  const inference::MapView view = ViewOf(map);
  impl_->ready = false;  // until the features are those of this map
  const float reference = impl_->model.ReferenceHeight(view);
  impl_->features = impl_->model.ComputeMapFeatures(view, reference, &impl_->workspace);
  impl_->reference = reference;
  impl_->rows = map.rows(), impl_->cols = map.cols();
  impl_->ready = true;
}

void LearnedMotionCost::UpdateMap(const terrain::HeightMap& map, int shift_rows, int shift_cols,
                                  const std::vector<CellRect>& changed) {
  const inference::CostModel& model = impl_->model;
  const auto& info = model.info();
  CheckChanged(map, changed);
  if (!impl_->ready || map.rows() != impl_->rows || map.cols() != impl_->cols) {
    SetMap(map);
    return;
  }
  CheckResolution(map.resolution());
  const inference::MapView view = ViewOf(map);
  // The policy of the header comment: a relative network keeps its
  // reference; a raw one needs the reference its file asks for.
  if (info.heights != "relative" && model.ReferenceHeight(view) != impl_->reference) {
    SetMap(map);
    return;
  }
  std::vector<inference::CellRect> rects;
  rects.reserve(changed.size());
  for (const CellRect& r : changed) rects.push_back({r.row0, r.col0, r.rows, r.cols});
  impl_->ready = false;  // a throw leaves features of no map
  model.UpdateFeatures(view, impl_->reference, shift_rows, shift_cols, rects, &impl_->features,
                       &impl_->workspace);
  impl_->ready = true;
}

void LearnedMotionCost::Query(const float* edges, std::int64_t count, float* out) const {
  STRIDE_CHECK_MSG(impl_->ready, "LearnedMotionCost::Query before SetMap");
  impl_->model.QueryEdges(impl_->features, edges, count, out, /*normalized=*/true);
}

double LearnedMotionCost::InfluenceRadius() const {
  const auto& info = impl_->model.info();
  return (info.patch_size / 2.0 + info.feature_stride + 1) * info.resolution;
}

}  // namespace stride::planner
