// `stride bench datagen`: throughput of the dataset job, 1 thread (the peer) against T threads.

#include "datagen_bench.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>

#include "../apps/commands.h"
#include "stride/core/error.h"
#include "stride/datagen/dataset_files.h"
#include "stride/datagen/dataset_job.h"

namespace stride::app {
namespace {

struct BenchArgs {
  std::string config{"configs/datagen.yaml"};
  std::int64_t samples{16};
  int threads{2};
  bool json{false};
};

void Run(const BenchArgs& a) {
  namespace fs = std::filesystem;
  datagen::DatagenOptions o = datagen::DatagenOptions::LoadFile(a.config);
  o.samples = a.samples;
  o.chunk_size = static_cast<int>(std::min<std::int64_t>(o.chunk_size, a.samples));
  o.Validate();
  o.Resolve();
  const fs::path root = fs::temp_directory_path() / ("stride-bench-datagen-" + std::to_string(getpid()));
  fs::remove_all(root);
  const auto run = [&](int threads) {
    datagen::JobOptions job;
    job.threads = threads;
    job.quiet = true;
    const std::string dir = (root / ("t" + std::to_string(threads))).string();
    const auto s = datagen::RunDatagen(o, dir, job);
    return std::make_pair(s, dir);
  };
  if (!a.json)
    std::fprintf(stderr, "bench datagen: %lld samples x %d trials, 1 thread, then %d threads...\n",
                 static_cast<long long>(o.samples), o.trials, a.threads);
  const auto [one, dir1] = run(1);
  const auto [many, dir2] = run(a.threads);
  bool identical = true;
  for (std::int64_t c = 0; c < o.num_chunks(); ++c)
    identical = identical && datagen::Sha256OfFile(dir1 + "/" + datagen::ChunkFileName(c)) ==
                                 datagen::Sha256OfFile(dir2 + "/" + datagen::ChunkFileName(c));
  fs::remove_all(root);
  const double r1 = one.samples_generated / one.wall_time, rn = many.samples_generated / many.wall_time;
  if (a.json) {
    PrintJson({{"samples", o.samples},
               {"trials", o.trials},
               {"one_thread", {{"wall_s", one.wall_time}, {"samples_per_s", r1}}},
               {"threads", a.threads},
               {"many_threads", {{"wall_s", many.wall_time}, {"samples_per_s", rn}}},
               {"speedup", rn / r1},
               {"identical_bytes", identical}});
    return;
  }
  std::printf("datagen throughput (%lld samples, K = %d, %u cores here)\n", static_cast<long long>(o.samples),
              o.trials, std::thread::hardware_concurrency());
  std::printf("  %-10s %10s %12s\n", "threads", "wall s", "samples/s");
  std::printf("  %-10d %10.2f %12.3f\n", 1, one.wall_time, r1);
  std::printf("  %-10d %10.2f %12.3f\n", a.threads, many.wall_time, rn);
  std::printf("  speedup %.2fx; outputs %s\n", rn / r1, identical ? "byte-identical" : "DIFFER");
}

}  // namespace

void RegisterDatagenBench(CLI::App& root) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "datagen", "Dataset job throughput (labelled samples/s), 1 thread against --threads, same run");
  cmd->add_option("--config", a->config, "Datagen config")->capture_default_str();
  cmd->add_option("--samples", a->samples, "Samples per run")->capture_default_str();
  cmd->add_option("--threads", a->threads, "Threads of the second run")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
