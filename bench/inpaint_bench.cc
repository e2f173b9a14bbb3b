// `stride bench inpaint`: how long filling a map's unknown cells takes, and
// how far the fill is from the known truth (a tilted plane with waves), for
// the planner's fill and for OpenCV's Telea inpainting (the planner's fill
// until issue 16) on the same maps.

#include "inpaint_bench.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/photo.hpp>
#include <string>
#include <vector>

#include "../apps/commands.h"
#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/planner/map_processing.h"

namespace stride::app {
namespace {

using Grid = terrain::HeightMap::Layer;

struct InpaintArgs {
  int size{500};
  int repeats{5};
  bool peer{true};
  bool json{false};
};

struct Case {
  std::string name;
  double fraction;  // of the cells unknown
  bool block;       // one square block, else scattered cells
};

// The truth: a 27 deg plane along rows with 5 cm waves, at 4 cm cells.
Grid Truth(int n) {
  Grid g(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      g(i, j) = static_cast<float>(0.02 * i + 0.01 * j + 0.05 * std::sin(0.1 * i) * std::cos(0.07 * j));
  return g;
}

Grid WithUnknown(const Grid& truth, const Case& c) {
  const int n = static_cast<int>(truth.rows());
  Grid g = truth;
  RandomStream rng(17);
  const int side = static_cast<int>(std::lround(std::sqrt(c.fraction) * n));
  const int begin = (n - side) / 2;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const bool unknown = c.block ? (i >= begin && i < begin + side && j >= begin && j < begin + side)
                                   : rng.Uniform(0.0, 1.0) < c.fraction;
      if (unknown) g(i, j) = std::numeric_limits<float>::quiet_NaN();
    }
  return g;
}

// OpenCV 4.6's Telea returns garbage for CV_32F; heights go through CV_16U,
// as the planner did.
Grid Telea(const Grid& input) {
  const int rows = static_cast<int>(input.rows()), cols = static_cast<int>(input.cols());
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (int k = 0; k < input.size(); ++k)
    if (!std::isnan(input.data()[k])) lo = std::min(lo, input.data()[k]), hi = std::max(hi, input.data()[k]);
  const double scale = hi > lo ? 65535.0 / (hi - lo) : 0.0;
  cv::Mat h(rows, cols, CV_16UC1), mask(rows, cols, CV_8UC1), filled;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const float v = input(i, j);
      mask.at<uchar>(i, j) = std::isnan(v) ? 255 : 0;
      h.at<std::uint16_t>(i, j) = std::isnan(v) ? 0 : cv::saturate_cast<std::uint16_t>((v - lo) * scale);
    }
  cv::inpaint(h, mask, filled, 3.0, cv::INPAINT_TELEA);
  Grid out = input;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      if (std::isnan(input(i, j))) out(i, j) = static_cast<float>(lo + (scale > 0 ? filled.at<std::uint16_t>(i, j) / scale : 0.0));
  return out;
}

// Largest error over the cells at least 8 cells from the border (there both
// fills extrapolate), m.
double InnerError(const Grid& filled, const Grid& truth) {
  const int n = static_cast<int>(truth.rows());
  return (filled - truth).block(8, 8, n - 16, n - 16).cwiseAbs().maxCoeff();
}

void Run(const InpaintArgs& a) {
  if (a.size < 32 || a.size > 4000) STRIDE_THROW_INPUT("--size: expected 32 to 4000 cells, got " << a.size);
  if (a.repeats < 1) STRIDE_THROW_INPUT("--repeats: expected >= 1, got " << a.repeats);
  const std::vector<Case> cases = {{"scattered_10", 0.1, false}, {"scattered_30", 0.3, false},
                                   {"scattered_60", 0.6, false}, {"block_30", 0.3, true},
                                   {"block_60", 0.6, true}};
  const Grid truth = Truth(a.size);
  const bool tty = !a.json && isatty(fileno(stderr));
  nlohmann::json rows = nlohmann::json::array();
  for (const Case& c : cases) {
    const Grid input = WithUnknown(truth, c);
    std::vector<double> times;
    Grid ours;
    for (int r = 0; r < a.repeats; ++r) {
      ours = input;
      const double begin = ThreadCpuSeconds();
      planner::FillUnknownHeights(&ours);
      times.push_back(ThreadCpuSeconds() - begin);
    }
    std::sort(times.begin(), times.end());
    nlohmann::json row = {{"case", c.name},
                          {"fill_s", times[times.size() / 2]},
                          {"fill_error_m", InnerError(ours, truth)}};
    if (a.peer) {
      if (tty) std::fprintf(stderr, "\rbench inpaint: %s, Telea (slow) ...   ", c.name.c_str());
      const double begin = ThreadCpuSeconds();
      const Grid telea = Telea(input);
      row["telea_s"] = ThreadCpuSeconds() - begin;
      row["telea_error_m"] = InnerError(telea, truth);
      row["speedup"] = row["telea_s"].get<double>() / row["fill_s"].get<double>();
    }
    rows.push_back(row);
  }
  if (tty) std::fprintf(stderr, "\r%60s\r", "");
  const nlohmann::json out = {{"size", a.size}, {"cpu", CpuModel()}, {"cases", rows}};
  if (a.json) {
    PrintJson(out);
    return;
  }
  std::printf("filling unknown cells, %d x %d map at 4 cm (27 deg plane with waves), CPU %s\n", a.size,
              a.size, CpuModel().c_str());
  std::printf("  %-14s %10s %12s", "unknown", "fill ms", "fill err m");
  if (a.peer) std::printf(" %10s %12s %8s", "Telea ms", "Telea err m", "speedup");
  std::printf("\n");
  for (const auto& r : rows) {
    std::printf("  %-14s %10.1f %12.4f", r["case"].get<std::string>().c_str(), 1e3 * r["fill_s"].get<double>(),
                r["fill_error_m"].get<double>());
    if (a.peer)
      std::printf(" %10.1f %12.4f %7.0fx", 1e3 * r["telea_s"].get<double>(), r["telea_error_m"].get<double>(),
                  r["speedup"].get<double>());
    std::printf("\n");
  }
  // Both fills are single-threaded: thread CPU time leaves out waits for a core.
  std::printf("(thread CPU time; fill: median of %d runs; errors: largest over cells 8 or more from the border)\n",
              a.repeats);
}

}  // namespace

void RegisterInpaintBench(CLI::App& root) {
  auto a = std::make_shared<InpaintArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "inpaint", "Filling a map's unknown cells, against OpenCV's Telea inpainting in the same run");
  cmd->add_option("--size", a->size, "Map side, cells (4 cm)")->capture_default_str();
  cmd->add_option("--repeats", a->repeats, "Runs of the fill per case (median)")->capture_default_str();
  cmd->add_flag("--no-peer{false}", a->peer, "Skip Telea (it takes seconds to a minute per case at 500)");
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
