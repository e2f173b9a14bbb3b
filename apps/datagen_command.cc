// `stride datagen`: the dataset generation job; `stride dataset info`: what a dataset holds.

#include <cmath>
#include <cstdio>
#include <iostream>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "../bench/datagen_bench.h"
#include "commands.h"
#include "stride/core/error.h"
#include "stride/core/progress.h"
#include "stride/datagen/dataset_info.h"
#include "stride/datagen/dataset_job.h"
#include "stride/terrain/render.h"

namespace stride::app {
namespace {

struct DatagenArgs {
  std::string config{"configs/datagen.yaml"};
  std::string out;
  std::int64_t samples{-1};
  std::int64_t seed{-1};
  int chunk_size{-1};
  int threads{0};
  int shard{0};
  int num_shards{1};
  bool json{false};
  bool quiet{false};
};

// "3 redraws (2 of 96 samples)" or why it is not known.
std::string InvalidSpawns(const nlohmann::json& info) {
  const auto& s = info["invalid_spawns"];
  if (s.is_null()) return "unknown (chunks made before spawn redraws were recorded)";
  return std::to_string(s["redraws"].get<std::int64_t>()) +
         (s["saturated"].get<bool>() ? "+" : "") + " redraws (" +
         std::to_string(s["samples"].get<std::int64_t>()) + " of " +
         std::to_string(info["samples_complete"].get<std::int64_t>()) + " samples)" +
         (s.value("unsettled", std::int64_t{0}) > 0
              ? "; " + std::to_string(s["unsettled"].get<std::int64_t>()) +
                    " samples settled at no draw, labelled at the last with those trials as falls"
              : std::string());
}

std::string Range(const nlohmann::json& q, const char* unit) {
  if (q.is_null()) return "none succeeded";
  char buf[128];
  std::snprintf(buf, sizeof(buf), "%.2f / %.2f / %.2f %s (p10 / median / p90), max %.2f", q["p10"].get<double>(),
                q["p50"].get<double>(), q["p90"].get<double>(), unit, q["max"].get<double>());
  return buf;
}

void RunDatagenCommand(const DatagenArgs& a) {
  datagen::DatagenOptions o = datagen::DatagenOptions::LoadFile(a.config);
  if (a.samples >= 0) o.samples = a.samples;
  if (a.seed >= 0) o.seed = static_cast<std::uint64_t>(a.seed);
  if (a.chunk_size >= 0) o.chunk_size = a.chunk_size;
  o.Validate();
  o.Resolve();
  if (a.out.empty()) STRIDE_THROW_INPUT("--out is required (the dataset directory)");
  datagen::JobOptions job;
  job.threads = a.threads;
  job.shard = a.shard;
  job.num_shards = a.num_shards;
  job.quiet = a.quiet || a.json;
  if (!job.quiet)
    std::fprintf(stderr, "datagen: %lld samples x %d trials in chunks of %d into %s (shard %d of %d)\n",
                 static_cast<long long>(o.samples), o.trials, o.chunk_size, a.out.c_str(), a.shard, a.num_shards);
  const datagen::JobSummary s = datagen::RunDatagen(o, a.out, job);
  const nlohmann::json info = datagen::InspectDataset(a.out, a.num_shards > 1 ? a.num_shards : 0);
  if (a.json) {
    PrintJson({{"samples_generated", s.samples_generated},
               {"chunks_generated", s.chunks_generated},
               {"chunks_reused", s.chunks_reused},
               {"chunks_owned", s.chunks_owned},
               {"wall_s", s.wall_time},
               {"samples_per_s", s.wall_time > 0 ? s.samples_generated / s.wall_time : 0.0},
               {"dataset", info}});
    return;
  }
  const auto& out = info["outcomes"];
  const double trials = std::max(1.0, out["success"].get<double>() + out["fall"].get<double>() +
                                          out["timeout"].get<double>() + out["stuck"].get<double>());
  std::printf("datagen: %lld samples (%lld trials) made in %s, %.2f samples/s; %lld chunks reused\n",
              static_cast<long long>(s.samples_generated), static_cast<long long>(s.trials),
              FormatDuration(s.wall_time).c_str(), s.wall_time > 0 ? s.samples_generated / s.wall_time : 0.0,
              static_cast<long long>(s.chunks_reused));
  std::printf("dataset %s: %lld of %lld samples complete (%lld of %lld chunks)%s\n", a.out.c_str(),
              static_cast<long long>(info["samples_complete"].get<std::int64_t>()),
              static_cast<long long>(info["samples_planned"].get<std::int64_t>()),
              static_cast<long long>(info["chunks_complete"].get<std::int64_t>()),
              static_cast<long long>(info["chunks_planned"].get<std::int64_t>()),
              info["complete"].get<bool>() ? "" : " (other shards or a resume make the rest)");
  std::printf("  trials: %.0f%% success, %.0f%% fall, %.0f%% timeout, %.0f%% stuck\n", 100 * out["success"].get<double>() / trials,
              100 * out["fall"].get<double>() / trials, 100 * out["timeout"].get<double>() / trials,
              100 * out["stuck"].get<double>() / trials);
  std::printf("  time:   %s\n  energy: %s\n", Range(info["time"], "s").c_str(), Range(info["energy"], "J").c_str());
  std::printf("  invalid spawns: %s\n", InvalidSpawns(info).c_str());
}

// --- dataset info ---------------------------------------------------------------

struct InfoArgs {
  std::string dir;
  std::string png;
  int num_shards{0};
  bool json{false};
};

const cv::Scalar kInk(40, 40, 40);

void Text(cv::Mat& im, const std::string& s, int x, int y, double scale = 0.4) {
  cv::putText(im, s, cv::Point(x, y), cv::FONT_HERSHEY_SIMPLEX, scale, kInk, 1, cv::LINE_AA);
}

// A framed plot area; returns the pixel rectangle inside the frame.
cv::Rect Frame(cv::Mat& im, cv::Rect r, const std::string& title, const std::string& x_label,
               const std::string& y_label) {
  cv::rectangle(im, r, kInk, 1);
  Text(im, title, r.x, r.y - 8, 0.5);
  Text(im, x_label, r.x + r.width / 2 - 30, r.y + r.height + 32);
  Text(im, y_label, r.x - 40, r.y - 8 + 0);
  return r;
}

void Histogram(cv::Mat& im, cv::Rect r, const nlohmann::json& h, const std::string& title, const std::string& unit) {
  Frame(im, r, title, unit, "");
  if (h.is_null()) {
    Text(im, "no successful trials", r.x + 10, r.y + 20);
    return;
  }
  const auto counts = h["counts"].get<std::vector<double>>();
  const double width = h["bin_width"].get<double>();
  const double top = std::max(1.0, *std::max_element(counts.begin(), counts.end()));
  const int n = static_cast<int>(counts.size());
  for (int b = 0; b < n; ++b) {
    const int x0 = r.x + r.width * b / n, x1 = r.x + r.width * (b + 1) / n;
    const int y = r.y + r.height - static_cast<int>(r.height * counts[b] / top);
    cv::rectangle(im, cv::Rect(x0 + 1, y, std::max(1, x1 - x0 - 2), r.y + r.height - y), cv::Scalar(180, 120, 60), cv::FILLED);
  }
  for (int t = 0; t <= 4; ++t) {
    char buf[32];
    const double v = width * n * t / 4;
    std::snprintf(buf, sizeof(buf), v >= 100 ? "%.0f" : "%.3g", v);
    Text(im, buf, r.x + r.width * t / 4 - 10, r.y + r.height + 15);
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.0f", top);
  Text(im, buf, r.x - 35, r.y + 10);
}

void RenderStats(const nlohmann::json& info, const std::string& path) {
  cv::Mat im(560, 1180, CV_8UC3, cv::Scalar(255, 255, 255));
  Text(im, "dataset " + info["directory"].get<std::string>() + ": " + std::to_string(info["samples_complete"].get<std::int64_t>()) +
               " samples, " + std::to_string(info["trials"].get<int>()) + " trials each",
       20, 24, 0.55);
  // Risk against difficulty, one line per terrain type.
  const cv::Rect r(70, 70, 560, 400);
  Frame(im, r, "risk (failure fraction) against difficulty, per terrain type", "difficulty", "risk");
  for (int t = 0; t <= 4; ++t) {
    char buf[16];
    std::snprintf(buf, sizeof(buf), "%.2f", t / 4.0);
    Text(im, buf, r.x + r.width * t / 4 - 12, r.y + r.height + 15);
    Text(im, buf, r.x - 38, r.y + r.height - r.height * t / 4 + 4);
  }
  const auto& types = info["per_type"];
  int k = 0;
  for (auto it = types.begin(); it != types.end(); ++it, ++k) {
    cv::Mat hue(1, 1, CV_8UC3, cv::Scalar(static_cast<double>(k * 180 / std::max<std::size_t>(1, types.size())), 220, 200));
    cv::cvtColor(hue, hue, cv::COLOR_HSV2BGR);
    const cv::Vec3b c = hue.at<cv::Vec3b>(0, 0);
    const cv::Scalar colour(c[0], c[1], c[2]);
    cv::Point prev(-1, -1);
    for (const auto& b : it.value()["risk_by_difficulty"]) {
      if (b["risk_mean"].is_null()) continue;
      const cv::Point p(r.x + static_cast<int>(r.width * b["difficulty"].get<double>()),
                        r.y + r.height - static_cast<int>(r.height * b["risk_mean"].get<double>()));
      cv::circle(im, p, 3, colour, cv::FILLED, cv::LINE_AA);
      if (prev.x >= 0) cv::line(im, prev, p, colour, 2, cv::LINE_AA);
      prev = p;
    }
    cv::line(im, cv::Point(650, 80 + 18 * k), cv::Point(670, 80 + 18 * k), colour, 3);
    char label[96];
    std::snprintf(label, sizeof(label), "%s (%lld, mean %.2f)", it.key().c_str(),
                  static_cast<long long>(it.value()["samples"].get<std::int64_t>()), it.value()["risk_mean"].get<double>());
    Text(im, label, 676, 84 + 18 * k);
  }
  Histogram(im, cv::Rect(880, 70, 270, 170), info["time_histogram"], "time to goal (successes)", "s");
  Histogram(im, cv::Rect(880, 300, 270, 170), info["energy_histogram"], "energy (successes)", "J");
  terrain::WritePng(path, im);
}

void RunInfo(const InfoArgs& a) {
  const nlohmann::json info = datagen::InspectDataset(a.dir, a.num_shards);
  if (!a.png.empty()) RenderStats(info, a.png);
  if (a.json) {
    PrintJson(info);
  } else {
    std::printf("%s: %lld of %lld samples, %lld of %lld chunks complete, %zu bad%s\n", a.dir.c_str(),
                static_cast<long long>(info["samples_complete"].get<std::int64_t>()),
                static_cast<long long>(info["samples_planned"].get<std::int64_t>()),
                static_cast<long long>(info["chunks_complete"].get<std::int64_t>()),
                static_cast<long long>(info["chunks_planned"].get<std::int64_t>()), info["chunks_bad"].size(),
                info["verified"].get<bool>() ? "; every listed chunk matches its sha256" : "");
    if (info["physics_version"].is_null())
      std::printf("  physics version: 1 (not recorded: made before manifests had physics_version)\n");
    else
      std::printf("  physics version: %s\n", info["physics_version"].dump().c_str());
    std::printf("  invalid spawns: %s\n", InvalidSpawns(info).c_str());
    for (const auto& b : info["chunks_bad"])
      std::printf("  chunk %lld: %s\n", static_cast<long long>(b["chunk"].get<std::int64_t>()),
                  b["problem"].get<std::string>().c_str());
    if (info.contains("shards"))
      for (const auto& s : info["shards"])
        std::printf("  shard %d: %lld of %lld chunks\n", s["shard"].get<int>(),
                    static_cast<long long>(s["chunks_done"].get<std::int64_t>()),
                    static_cast<long long>(s["chunks_owned"].get<std::int64_t>()));
    std::printf("  time:   %s\n  energy: %s\n", Range(info["time"], "s").c_str(), Range(info["energy"], "J").c_str());
    std::printf("  %-16s %8s %6s %20s %20s\n", "type", "samples", "risk", "time p10/p50/p90 s", "energy p50 J");
    for (auto it = info["per_type"].begin(); it != info["per_type"].end(); ++it) {
      const auto& t = it.value();
      char time[64] = "-", energy[32] = "-";
      if (!t["time"].is_null()) {
        std::snprintf(time, sizeof(time), "%.2f/%.2f/%.2f", t["time"]["p10"].get<double>(), t["time"]["p50"].get<double>(),
                      t["time"]["p90"].get<double>());
        std::snprintf(energy, sizeof(energy), "%.0f", t["energy"]["p50"].get<double>());
      }
      std::printf("  %-16s %8lld %6.2f %20s %20s\n", it.key().c_str(), static_cast<long long>(t["samples"].get<std::int64_t>()),
                  t["risk_mean"].get<double>(), time, energy);
    }
    if (!a.png.empty()) std::printf("  picture: %s\n", a.png.c_str());
  }
  if (!info["verified"].get<bool>()) STRIDE_THROW_INPUT(a.dir << ": " << info["chunks_bad"].size() << " chunk(s) failed verification");
}

}  // namespace

void RegisterDatagenCommands(CLI::App& root) {
  auto a = std::make_shared<DatagenArgs>();
  CLI::App* cmd = root.add_subcommand("datagen", "Generate a labelled dataset (resumes when --out holds a matching partial run)");
  cmd->add_option("--config", a->config, "Datagen config (YAML, a 'datagen' section)")->capture_default_str();
  cmd->add_option("--out", a->out, "Dataset directory (created; resumed if it holds the same configuration)")->required();
  cmd->add_option("--samples", a->samples, "Override datagen.samples");
  cmd->add_option("--seed", a->seed, "Override datagen.seed");
  cmd->add_option("--chunk-size", a->chunk_size, "Override datagen.chunk_size");
  cmd->add_option("--threads", a->threads, "Worker threads, one Bullet world each (default: all cores)");
  cmd->add_option("--shard", a->shard, "This process's shard: takes chunks c with c % num-shards == shard");
  cmd->add_option("--num-shards", a->num_shards, "Number of shard processes filling the directory");
  cmd->add_flag("--json", a->json, "Print the summary as JSON (no progress output)");
  cmd->add_flag("--quiet", a->quiet, "No progress output");
  cmd->callback([a] { RunDatagenCommand(*a); });

  CLI::App* dataset = root.add_subcommand("dataset", "Inspect datasets");
  dataset->require_subcommand(1);
  auto i = std::make_shared<InfoArgs>();
  CLI::App* info = dataset->add_subcommand("info", "Completeness, checksum verification and label statistics of a dataset");
  info->add_option("dir", i->dir, "Dataset directory")->required();
  info->add_option("--png", i->png, "Draw the statistics into this .png");
  info->add_option("--num-shards", i->num_shards, "Also show chunks done of chunks owned for this many shards");
  info->add_flag("--json", i->json, "Print the report as JSON");
  info->callback([i] { RunInfo(*i); });

  RegisterDatagenBench(root);
}

}  // namespace stride::app
