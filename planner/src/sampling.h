#pragma once

// The planner's graph and its sampler (internal to the planner): vertices in
// a bucket grid for neighbour queries, and ArtPlanner's sampling
// distribution over cells, (traversability filter) x (inverse vertex
// density), with the share of unknown cells capped.

#include <array>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <unordered_map>
#include <utility>
#include <vector>

#include "stride/core/random.h"
#include "stride/planner/planner.h"

namespace stride::planner {

// Vertices in a bucket grid for neighbour queries; directed edges.
struct Graph {
  std::vector<Pose3> poses;
  std::vector<std::array<int, 2>> edges;  // directed
  double bucket{0.5};
  // A vertex's position beside its id, so that a neighbour search reads
  // its buckets front to back rather than poses at random.
  struct Member {
    double x, y;
    int id;
  };
  std::unordered_map<std::int64_t, std::vector<Member>> buckets;

  // Adds a vertex connected to its k nearest neighbours within `radius` (both directions).
  int Add(const Pose3& p, double radius, int k);
  // Adds a vertex with no edge (its edges are known: a graph carried over).
  int AddUnconnected(const Pose3& p);
  // Connects vertex `id` to its k nearest other vertices within `radius` (both directions).
  void Connect(int id, double radius, int k);

 private:
  static std::int64_t Key(int bx, int by) {
    return (static_cast<std::int64_t>(bx) << 32) ^ (by & 0xffffffff);
  }
  std::pair<int, int> Bucket(const Pose3& p) const;
  std::vector<std::pair<double, int>> near_;  // Connect's scratch
};

// Splits independent work, fn(begin, end) over [0, n), between the calling
// thread and threads - 1 helpers that live as long as the object (the
// planner runs thousands of small batches of reachability checks a query).
// Which thread takes which part is fixed by n alone; what fn throws, on any
// thread, Run throws once every part has ended.
class Workers {
 public:
  explicit Workers(int threads);
  ~Workers();
  Workers(const Workers&) = delete;
  Workers& operator=(const Workers&) = delete;

  void Run(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn);

 private:
  void Help(int index);

  const int parts_;  // threads, the calling one included
  std::mutex mutex_;
  std::condition_variable start_, done_;
  const std::function<void(std::size_t, std::size_t)>* job_{nullptr};
  std::size_t n_{0};
  std::uint64_t round_{0};
  int pending_{0};
  bool stop_{false};
  std::exception_ptr helper_error_;  // the first a helper threw this round
  std::vector<std::thread> helpers_;
};

// Sampling distribution over cells: (traversability filter) x (inverse vertex
// density), with the share of unknown cells capped (ArtPlanner's sampler).
// The density lives on a grid of density_sigma / 2 cells; each map cell
// takes the weight of the density cell its centre rounds to, so a draw picks
// a density cell by its summed weight, then one of its filter cells
// uniformly: the same distribution as a draw over map cells, at the cost of
// the coarse grid per Rebuild (a 40 m map has 1e6 cells and 3e4 density cells).
class CellSampler {
 public:
  CellSampler(const terrain::HeightMap& map, const terrain::HeightMap::Layer& foothold,
              const terrain::HeightMap::Layer& unknown, const PlannerOptions::Sampling& options);

  bool empty() const { return total_ <= 0; }
  // m^2 of the cells a sample may be drawn in (the robot could stand there).
  double area() const { return area_; }

  void AddVertex(const Eigen::Vector3d& p);
  // Cumulative weights from the current density.
  void Rebuild();
  // A position drawn from the distribution.
  Eigen::Vector2d Draw(RandomStream& rng) const;

 private:
  const terrain::HeightMap& map_;
  const PlannerOptions::Sampling& o_;
  double cell_{0.25};
  int drows_{0}, dcols_{0};
  double area_{0};
  std::vector<double> density_;
  std::vector<double> factors_;  // AddVertex's scratch
  // Filter cells (flat map indices) grouped by density cell: known ones in
  // known_cells_[known_begin_[d], known_begin_[d + 1]), likewise unknown.
  std::vector<int> known_cells_, unknown_cells_;
  std::vector<int> known_begin_, unknown_begin_;
  std::vector<double> known_cdf_, unknown_cdf_;
  double known_total_{0}, unknown_total_{0}, total_{0};
};

}  // namespace stride::planner
