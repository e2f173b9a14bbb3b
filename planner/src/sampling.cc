#include "sampling.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <utility>

namespace stride::planner {

std::pair<int, int> Graph::Bucket(const Pose3& p) const {
  return {static_cast<int>(std::floor(p.position.x() / bucket)),
          static_cast<int>(std::floor(p.position.y() / bucket))};
}

int Graph::AddUnconnected(const Pose3& p) {
  const int id = static_cast<int>(poses.size());
  const auto [bx, by] = Bucket(p);
  poses.push_back(p);
  buckets[Key(bx, by)].push_back({p.position.x(), p.position.y(), id});
  return id;
}

int Graph::Add(const Pose3& p, double radius, int k) {
  const int id = AddUnconnected(p);
  Connect(id, radius, k);
  return id;
}

void Graph::Connect(int id, double radius, int k) {
  const Pose3& p = poses[id];
  const auto [bx, by] = Bucket(p);
  std::vector<std::pair<double, int>>& near = near_;
  near.clear();
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy) {
      const auto it = buckets.find(Key(bx + dx, by + dy));
      if (it == buckets.end()) continue;
      for (const Member& other : it->second) {
        const double dx = other.x - p.position.x(), dy = other.y - p.position.y();
        const double d = std::sqrt(dx * dx + dy * dy);
        if (d <= radius && d > 1e-6) near.emplace_back(d, other.id);
      }
    }
  // The k nearest, nearest first (ties by id, as a full sort orders them).
  if (static_cast<int>(near.size()) > k) {
    std::nth_element(near.begin(), near.begin() + k, near.end());
    near.resize(k);
  }
  std::sort(near.begin(), near.end());
  for (const auto& [d, other] : near) {
    edges.push_back({id, other});
    edges.push_back({other, id});
  }
}

Workers::Workers(int threads) : parts_(std::max(1, threads)) {
  for (int k = 1; k < parts_; ++k) helpers_.emplace_back(&Workers::Help, this, k);
}

Workers::~Workers() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  start_.notify_all();
  for (auto& t : helpers_) t.join();
}

void Workers::Run(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn) {
  const auto parts = static_cast<std::size_t>(parts_);
  if (parts == 1 || n < 2) {
    fn(0, n);
    return;
  }
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    job_ = &fn;
    n_ = n;
    pending_ = parts_ - 1;
    ++round_;
  }
  start_.notify_all();
  std::exception_ptr error;
  try {
    fn(0, n / parts);
  } catch (...) {
    error = std::current_exception();
  }
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return pending_ == 0; });
  job_ = nullptr;
  if (!error) error = std::exchange(helper_error_, nullptr);
  helper_error_ = nullptr;
  if (error) std::rethrow_exception(error);
}

void Workers::Help(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    const std::function<void(std::size_t, std::size_t)>* job;
    std::size_t n;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [&] { return stop_ || round_ != seen; });
      if (stop_) return;
      seen = round_;
      job = job_;
      n = n_;
    }
    const auto parts = static_cast<std::size_t>(parts_);
    std::exception_ptr error;
    try {
      (*job)(n * index / parts, n * (index + 1) / parts);
    } catch (...) {
      error = std::current_exception();
    }
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (error && !helper_error_) helper_error_ = error;
      --pending_;
    }
    done_.notify_one();
  }
}

CellSampler::CellSampler(const terrain::HeightMap& map, const terrain::HeightMap::Layer& foothold,
                         const terrain::HeightMap::Layer& unknown,
                         const PlannerOptions::Sampling& o)
    : map_(map), o_(o) {
  const int rows = map.rows(), cols = map.cols();
  // A robot centred here could have feet on footholds: a foothold within
  // 0.4 m (a square window), counted with a summed-area table.
  const int r = std::max(1, static_cast<int>(std::lround(0.4 / map.resolution())));
  std::vector<int> sum(static_cast<std::size_t>(rows + 1) * (cols + 1), 0);
  const auto at = [&](int i, int j) -> int& {
    return sum[static_cast<std::size_t>(i) * (cols + 1) + j];
  };
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      at(i + 1, j + 1) = at(i, j + 1) + at(i + 1, j) - at(i, j) + (foothold(i, j) > 0);

  cell_ = o.density_sigma / 2;
  drows_ = static_cast<int>(std::ceil(rows * map.resolution() / cell_)) + 1;
  dcols_ = static_cast<int>(std::ceil(cols * map.resolution() / cell_)) + 1;
  const std::size_t dcells = static_cast<std::size_t>(drows_) * dcols_;
  density_.assign(dcells, 0.0);
  // The density cell of each filter cell, then the cells grouped by it (a counting sort).
  std::vector<int> dcell(static_cast<std::size_t>(rows) * cols, -1);
  known_begin_.assign(dcells + 1, 0);
  unknown_begin_.assign(dcells + 1, 0);
  std::int64_t filter_cells = 0;
  for (int i = 0; i < rows; ++i) {
    const int a = static_cast<int>(std::lround(i * map.resolution() / cell_));
    const int i0 = std::max(0, i - r), i1 = std::min(rows, i + r + 1);
    for (int j = 0; j < cols; ++j) {
      const int j0 = std::max(0, j - r), j1 = std::min(cols, j + r + 1);
      const bool near_foothold = at(i1, j1) - at(i0, j1) - at(i1, j0) + at(i0, j0) > 0;
      if (!near_foothold && unknown(i, j) == 0) continue;
      const int b = static_cast<int>(std::lround(j * map.resolution() / cell_));
      const int d = a * dcols_ + b;
      dcell[static_cast<std::size_t>(i) * cols + j] = d;
      ++(unknown(i, j) != 0 ? unknown_begin_ : known_begin_)[d + 1];
      ++filter_cells;
    }
  }
  area_ = static_cast<double>(filter_cells) * map.resolution() * map.resolution();
  for (std::size_t d = 0; d < dcells; ++d) {
    known_begin_[d + 1] += known_begin_[d];
    unknown_begin_[d + 1] += unknown_begin_[d];
  }
  known_cells_.resize(known_begin_.back());
  unknown_cells_.resize(unknown_begin_.back());
  std::vector<int> known_fill(known_begin_.begin(), known_begin_.end() - 1);
  std::vector<int> unknown_fill(unknown_begin_.begin(), unknown_begin_.end() - 1);
  for (int k = 0; k < rows * cols; ++k) {
    const int d = dcell[k];
    if (d < 0) continue;
    if (unknown(k / cols, k % cols) != 0) {
      unknown_cells_[unknown_fill[d]++] = k;
    } else {
      known_cells_[known_fill[d]++] = k;
    }
  }
  Rebuild();
}

void CellSampler::AddVertex(const Eigen::Vector3d& p) {
  const double u = (p.x() - map_.origin().x()) / cell_, v = (p.y() - map_.origin().y()) / cell_;
  const int reach = static_cast<int>(std::ceil(3 * o_.density_sigma / cell_));
  const int ci = static_cast<int>(std::lround(u)), cj = static_cast<int>(std::lround(v));
  // The Gaussian is separable: a row of factors times a column of factors.
  const double k = cell_ * cell_ / (2 * o_.density_sigma * o_.density_sigma);
  const int a0 = std::max(0, ci - reach), a1 = std::min(drows_ - 1, ci + reach);
  const int b0 = std::max(0, cj - reach), b1 = std::min(dcols_ - 1, cj + reach);
  if (a0 > a1 || b0 > b1) return;
  std::vector<double>& col = factors_;
  col.resize(b1 - b0 + 1);
  for (int b = b0; b <= b1; ++b) col[b - b0] = std::exp(-k * (b - v) * (b - v));
  for (int a = a0; a <= a1; ++a) {
    const double row = std::exp(-k * (a - u) * (a - u));
    double* d = &density_[static_cast<std::size_t>(a) * dcols_];
    for (int b = b0; b <= b1; ++b) d[b] += row * col[b - b0];
  }
}

void CellSampler::Rebuild() {
  const std::size_t dcells = density_.size();
  known_cdf_.resize(dcells);
  unknown_cdf_.resize(dcells);
  double known = 0, unknown = 0;
  for (std::size_t d = 0; d < dcells; ++d) {
    const double w = 1.0 / (1.0 + density_[d]);
    known += w * (known_begin_[d + 1] - known_begin_[d]);
    unknown += w * (unknown_begin_[d + 1] - unknown_begin_[d]);
    known_cdf_[d] = known;
    unknown_cdf_[d] = unknown;
  }
  known_total_ = known;
  unknown_total_ = unknown;
  total_ = known + unknown;
}

Eigen::Vector2d CellSampler::Draw(RandomStream& rng) const {
  const double share = unknown_total_ / std::max(total_, 1e-300);
  const bool use_unknown = unknown_total_ > 0 &&
                           (known_total_ <= 0 || rng.Uniform() < std::min(share, o_.unknown_share));
  const auto& cdf = use_unknown ? unknown_cdf_ : known_cdf_;
  const auto& begin = use_unknown ? unknown_begin_ : known_begin_;
  const auto& cells = use_unknown ? unknown_cells_ : known_cells_;
  const double target = rng.Uniform() * (use_unknown ? unknown_total_ : known_total_);
  // The first density cell whose cumulative weight exceeds the target; one
  // with no cell has no weight, so upper_bound never stops on it unless
  // rounding puts the target at the very end: step back to a non-empty one.
  auto d = static_cast<std::size_t>(std::upper_bound(cdf.begin(), cdf.end(), target) - cdf.begin());
  d = std::min(d, cdf.size() - 1);
  while (d > 0 && begin[d + 1] == begin[d]) --d;
  const int count = begin[d + 1] - begin[d];
  const int pick = begin[d] + std::min(count - 1, static_cast<int>(rng.Uniform() * count));
  const int k = cells[pick];
  const Eigen::Vector2d c = map_.CellCenter({k / map_.cols(), k % map_.cols()});
  return c + map_.resolution() * Eigen::Vector2d(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5));
}

}  // namespace stride::planner
