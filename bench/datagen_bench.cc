// `stride bench datagen`: throughput of the dataset job, and where its time
// goes. Three runs of the same samples: Bullet's own height-field query on 1
// thread (the peer: the job before HeightFieldShape), the job on 1 thread,
// the job on T threads. Their chunks must be byte-identical.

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
  const auto run = [&](int threads, bool bullet_height_field, const char* name) {
    datagen::DatagenOptions oo = o;
    oo.rollout.simulation.bullet_height_field = bullet_height_field;
    datagen::JobOptions job;
    job.threads = threads;
    job.quiet = true;
    const std::string dir = (root / name).string();
    return std::make_pair(datagen::RunDatagen(oo, dir, job), dir);
  };
  if (!a.json)
    std::fprintf(stderr,
                 "bench datagen: %lld samples x %d trials: Bullet's height field on 1 thread, "
                 "then 1 and %d threads...\n",
                 static_cast<long long>(o.samples), o.trials, a.threads);
  const auto [peer, dir0] = run(1, true, "bullet");
  const auto [one, dir1] = run(1, false, "one");
  const auto [many, dir2] = run(a.threads, false, "many");
  bool identical = true;
  for (std::int64_t c = 0; c < o.num_chunks(); ++c) {
    const std::string f = datagen::Sha256OfFile(dir1 + "/" + datagen::ChunkFileName(c));
    identical = identical && f == datagen::Sha256OfFile(dir0 + "/" + datagen::ChunkFileName(c)) &&
                f == datagen::Sha256OfFile(dir2 + "/" + datagen::ChunkFileName(c));
  }
  fs::remove_all(root);
  const auto rate = [](const datagen::JobSummary& s) { return s.samples_generated / s.wall_time; };
  const double r0 = rate(peer), r1 = rate(one), rn = rate(many);
  // Shares of the 1-thread run's labelling time.
  const datagen::TimeUse& u = one.time_use;
  const double other = std::max(0.0, u.labelling - u.setup - u.physics - u.controller);
  const double total = std::max(u.labelling, 1e-12);
  if (a.json) {
    PrintJson({{"samples", o.samples},
               {"trials", o.trials},
               {"bullet_height_field", {{"wall_s", peer.wall_time}, {"samples_per_s", r0}}},
               {"one_thread", {{"wall_s", one.wall_time}, {"samples_per_s", r1}}},
               {"threads", a.threads},
               {"many_threads", {{"wall_s", many.wall_time}, {"samples_per_s", rn}}},
               {"speedup_over_bullet_height_field", r1 / r0},
               {"speedup", rn / r1},
               {"time_use_s",
                {{"setup", u.setup},
                 {"physics", u.physics},
                 {"controller", u.controller},
                 {"other", other},
                 {"labelling", u.labelling}}},
               {"identical_bytes", identical}});
    return;
  }
  std::printf("datagen throughput (%lld samples, K = %d, %u cores here)\n",
              static_cast<long long>(o.samples), o.trials, std::thread::hardware_concurrency());
  std::printf("  %-28s %10s %12s\n", "run", "wall s", "samples/s");
  std::printf("  %-28s %10.2f %12.3f\n", "Bullet's height field, 1", peer.wall_time, r0);
  std::printf("  %-28s %10.2f %12.3f\n", "1 thread", one.wall_time, r1);
  const std::string many_name = std::to_string(a.threads) + " threads";
  std::printf("  %-28s %10.2f %12.3f\n", many_name.c_str(), many.wall_time, rn);
  std::printf("  height field %.2fx faster than Bullet's; %d threads %.2fx one; outputs %s\n",
              r1 / r0, a.threads, rn / r1, identical ? "byte-identical" : "DIFFER");
  std::printf(
      "  time of a sample (1 thread): physics %.0f%%, controller %.0f%%, setup %.0f%%, "
      "other %.0f%%\n",
      100 * u.physics / total, 100 * u.controller / total, 100 * u.setup / total,
      100 * other / total);
}

}  // namespace

void RegisterDatagenBench(CLI::App& root) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* cmd = BenchCommand(root).add_subcommand(
      "datagen",
      "Dataset job throughput (labelled samples/s) against Bullet's height field, 1 thread and "
      "--threads, and where the time goes");
  cmd->add_option("--config", a->config, "Datagen config")->capture_default_str();
  cmd->add_option("--samples", a->samples, "Samples per run")->capture_default_str();
  cmd->add_option("--threads", a->threads, "Threads of the second run")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
