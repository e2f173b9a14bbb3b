// `stride infer`: batched cost query of a weights file on a map; and
// `stride bench infer`: the same query timed against PyTorch in the same run.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <tuple>

#include "commands.h"
#include "stride/core/error.h"
#include "stride/inference/cost_model.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/npz.h"

#ifndef STRIDE_PYTHON_DEFAULT
#define STRIDE_PYTHON_DEFAULT "python3"
#endif
#ifndef STRIDE_SOURCE_DEFAULT
#define STRIDE_SOURCE_DEFAULT "."
#endif

namespace stride::app {
namespace {

namespace fs = std::filesystem;
using inference::CostModel;

struct InferArgs {
  std::string weights, map, edges, out;
  int threads{1};
  std::string precision{"fp32"};
  bool json{false};
};

// Edges file: float32 or float64 [B, 6].
std::vector<float> LoadEdges(const std::string& path) {
  const terrain::NpyArray a = terrain::ReadNpy(path);
  inference::CheckEdgeShape(a.shape, path);
  if (a.dtype != terrain::DType::kFloat32 && a.dtype != terrain::DType::kFloat64)
    STRIDE_THROW_INPUT(path << ": edges must be float32 (or float64), got "
                            << terrain::DTypeName(a.dtype));
  return a.ToFloats();
}

void RunInfer(const InferArgs& a) {
  CostModel::Options options;
  options.num_threads = a.threads;
  options.precision = a.precision;
  const CostModel model = CostModel::Load(a.weights, options);
  const terrain::HeightMap map = terrain::LoadHeightMap(a.map);
  const std::vector<float> edges = LoadEdges(a.edges);
  const auto t0 = std::chrono::steady_clock::now();
  const inference::FeatureMap features =
      model.ComputeMapFeatures({map.elevation().data(), map.rows(), map.cols(), map.resolution(),
                                map.origin().x(), map.origin().y()});
  const auto t1 = std::chrono::steady_clock::now();
  std::vector<float> costs;
  try {
    costs = model.QueryEdges(features, edges);
  } catch (const InputError& e) {
    STRIDE_THROW_INPUT(a.edges << ": " << e.what());
  }
  const auto t2 = std::chrono::steady_clock::now();
  const std::size_t count = edges.size() / 6;
  terrain::WriteNpy(a.out,
                    terrain::NpyArray::From(terrain::DType::kFloat32, {count, 3}, costs.data()));
  const double map_s = std::chrono::duration<double>(t1 - t0).count();
  const double head_s = std::chrono::duration<double>(t2 - t1).count();
  if (a.json) {
    PrintJson({{"weights", a.weights},
               {"arch", model.info().arch},
               {"edges", count},
               {"out", a.out},
               {"isa", model.info().isa},
               {"precision", model.info().precision},
               {"precision_note", model.info().precision_note},
               {"threads", a.threads},
               {"map_pass_s", map_s},
               {"head_s", head_s}});
  } else {
    std::printf("%s: %zu edges on a %d x %d map -> %s (map pass %.1f ms, head %.1f ms, %s, %s)\n",
                model.info().arch.c_str(), count, map.rows(), map.cols(), a.out.c_str(),
                1e3 * map_s, 1e3 * head_s, model.info().isa.c_str(),
                model.info().precision.c_str());
  }
}

// ---- bench infer ---------------------------------------------------------------

struct BenchArgs {
  std::string arch{"artplanner"};
  std::string weights;
  int threads{1};
  int edges{50000};
  int rows{200};
  int repeats{5};
  std::string isa;
  std::string precision{"fp32"};
  bool json{false};
};

std::string Python() {
  const char* env = std::getenv("STRIDE_PYTHON");
  return env != nullptr && *env ? env : STRIDE_PYTHON_DEFAULT;
}

std::string SourceDir() {
  const char* env = std::getenv("STRIDE_SOURCE_DIR");
  return env != nullptr && *env ? env : STRIDE_SOURCE_DEFAULT;
}

std::string Run(const std::string& cmd) {
  std::string out;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) throw std::runtime_error("cannot run: " + cmd);
  char buf[4096];
  while (std::fgets(buf, sizeof buf, pipe) != nullptr) out += buf;
  if (pclose(pipe) != 0) throw std::runtime_error("failed (" + out + "): " + cmd);
  return out;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

void RunBench(const BenchArgs& a) {
  if (a.threads < 1 || a.edges < 1 || a.rows < 1 || a.repeats < 1)
    STRIDE_THROW_INPUT("bench infer: --threads, --edges, --rows and --repeats must be >= 1");
  const fs::path dir =
      fs::temp_directory_path() / ("stride-bench-infer-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  struct Cleanup {
    fs::path d;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(d, ec);
    }
  } cleanup{dir};
  const std::string src = SourceDir();
  std::string weights = a.weights;
  if (weights.empty()) {
    const char* known[] = {"artplanner", "artplanner_light", "stride_net", "stride_small",
                           "stride_small_padded"};
    if (std::find(std::begin(known), std::end(known), a.arch) == std::end(known))
      STRIDE_THROW_INPUT(
          "bench infer: --arch must be artplanner, artplanner_light, stride_net, stride_small or "
          "stride_small_padded, got '"
          << a.arch << "'");
    weights = (dir / "w.safetensors").string();
    Run(Python() + " " + src + "/weights/export.py --arch " + a.arch + " --random --seed 0 --out " +
        weights + " >/dev/null");
  }
  CostModel::Options options;
  options.num_threads = a.threads;
  options.isa = a.isa;
  const CostModel model = CostModel::Load(weights, options);
  const double res = model.info().resolution;

  // A random map (smooth waves plus steps) and random edges of up to 0.5 m.
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<float> heights(static_cast<std::size_t>(a.rows) * a.rows);
  for (int i = 0; i < a.rows; ++i)
    for (int j = 0; j < a.rows; ++j)
      heights[i * a.rows + j] =
          static_cast<float>(0.3 * std::sin(0.11 * i + 0.3) * std::cos(0.07 * j) +
                             (uni(rng) > 0.8 ? 0.1 : 0.0) + 0.02 * uni(rng));
  std::vector<float> edges(6 * static_cast<std::size_t>(a.edges));
  const double extent = (a.rows - 1) * res;
  for (int b = 0; b < a.edges; ++b) {
    const double sx = extent * uni(rng), sy = extent * uni(rng), d = 0.5 * uni(rng),
                 t = 6.283 * uni(rng);
    const float e[6] = {float(sx),
                        float(sy),
                        float(6.283 * uni(rng) - 3.1416),
                        float(sx + d * std::cos(t)),
                        float(sy + d * std::sin(t)),
                        float(6.283 * uni(rng) - 3.1416)};
    std::copy(e, e + 6, &edges[6 * b]);
  }
  const std::size_t rows = a.rows, count = a.edges;
  terrain::WriteNpy(
      (dir / "h.npy").string(),
      terrain::NpyArray::From(terrain::DType::kFloat32, {rows, rows}, heights.data()));
  terrain::WriteNpy((dir / "e.npy").string(),
                    terrain::NpyArray::From(terrain::DType::kFloat32, {count, 6}, edges.data()));

  // stride: warm-up twice, then the median of `repeats`; with --precision
  // bf16 the bf16 model runs too, each repeat right after the fp32 one (the
  // machine's load changes less between them than between two runs).
  const CostModel bf16 = [&] {
    CostModel::Options o = options;
    o.precision = a.precision;
    return model.WithOptions(o);
  }();
  const bool compare = a.precision != "fp32";
  struct Timed {
    std::vector<float> out;
    std::vector<double> map_t, head_t, total_t;
  };
  inference::Workspace ws;
  inference::FeatureMap f;
  auto time_once = [&](const CostModel& m, Timed& t, bool keep) {
    t.out.resize(3 * count);
    const auto t0 = std::chrono::steady_clock::now();
    m.ComputeFeatures({heights.data(), a.rows, a.rows, res, 0.0, 0.0}, &f, &ws);
    const auto t1 = std::chrono::steady_clock::now();
    m.QueryEdges(f, edges.data(), a.edges, t.out.data(), true, &ws);
    const auto t2 = std::chrono::steady_clock::now();
    if (!keep) return;
    t.map_t.push_back(std::chrono::duration<double>(t1 - t0).count());
    t.head_t.push_back(std::chrono::duration<double>(t2 - t1).count());
    t.total_t.push_back(std::chrono::duration<double>(t2 - t0).count());
  };
  Timed fp, low;
  for (int r = 0; r < a.repeats + 2; ++r) {
    time_once(model, fp, r >= 2);
    if (compare) time_once(bf16, low, r >= 2);
  }
  const std::vector<float>& out = fp.out;
  const std::vector<double>&map_t = fp.map_t, &head_t = fp.head_t, &total_t = fp.total_t;

  // Single-edge latency after the (fp32) map pass: one edge per call, as a
  // planner asks while it expands the graph, with no workspace (the engine
  // keeps one per thread). Median over 5 rounds of per-query time.
  std::vector<double> single_t;
  {
    model.ComputeFeatures({heights.data(), a.rows, a.rows, res, 0.0, 0.0}, &f, &ws);
    const int per_round = std::min(a.edges, 2000);
    float one[3];
    for (int round = 0; round < 6; ++round) {
      const auto t0 = std::chrono::steady_clock::now();
      for (int b = 0; b < per_round; ++b)
        model.QueryEdges(f, edges.data() + 6 * static_cast<std::size_t>(b), 1, one, true);
      const auto t1 = std::chrono::steady_clock::now();
      if (round > 0) single_t.push_back(std::chrono::duration<double>(t1 - t0).count() / per_round);
    }
  }
  const double single_s = Median(single_t);

  // PyTorch, same inputs and thread count; its outputs are compared too.
  std::ostringstream cmd;
  cmd << Python() << " " << src << "/bench/bench_infer_torch.py --weights " << weights
      << " --heights " << (dir / "h.npy").string() << " --edges " << (dir / "e.npy").string()
      << " --resolution " << res << " --threads " << a.threads << " --repeats " << a.repeats
      << " --out " << (dir / "ref.npy").string();
  const nlohmann::json torch = nlohmann::json::parse(Run(cmd.str()));
  const std::vector<float> ref = terrain::ReadNpy((dir / "ref.npy").string()).ToFloats();
  // Errors relative to max(1, |ref|). The peer computes motion features in
  // float32 (its fast path), so an edge whose yaw change sits at +-pi may wrap
  // the other way: the 99.9th percentile is the parity figure, the max is shown.
  std::vector<double> errs;
  for (std::size_t i = 0; i < ref.size() && i < out.size(); ++i)
    errs.push_back(std::abs(double(out[i]) - ref[i]) / std::max(1.0, std::abs(double(ref[i]))));
  std::sort(errs.begin(), errs.end());
  const double max_err = errs.empty() ? 0.0 : errs.back();
  const double p999_err =
      errs.empty() ? 0.0 : errs[static_cast<std::size_t>(0.999 * (errs.size() - 1))];

  nlohmann::json result;
  const std::pair<const char*, const std::vector<double>*> parts[] = {
      {"map_pass", &map_t}, {"head", &head_t}, {"total", &total_t}};
  for (const auto& [name, times] : parts) {
    const double s = Median(*times), t = torch[name].get<double>();
    result[name] = {{"stride_s", s}, {"torch_s", t}, {"ratio", t / s}};
  }
  // bf16 against fp32 on the same inputs: risk absolute, time and energy
  // relative with the output's RMS as the floor (as the tests measure it).
  nlohmann::json low_json;
  if (compare) {
    for (const auto& [name, times, ref_times] :
         {std::tuple{"map_pass", &low.map_t, &map_t}, std::tuple{"head", &low.head_t, &head_t},
          std::tuple{"total", &low.total_t, &total_t}}) {
      const double s = Median(*times), s32 = Median(*ref_times);
      low_json[name] = {{"stride_s", s}, {"fp32_s", s32}, {"speedup", s32 / s}};
    }
    double rms[2] = {0.0, 0.0}, worst[3] = {0.0, 0.0, 0.0};
    for (std::size_t i = 0; i < out.size(); ++i)
      if (i % 3 < 2) rms[i % 3] += double(out[i]) * out[i] / double(count);
    for (std::size_t i = 0; i < out.size(); ++i) {
      const double d = std::abs(double(low.out[i]) - out[i]);
      const double e =
          i % 3 == 2 ? d : d / std::max(std::abs(double(out[i])), std::sqrt(rms[i % 3]));
      worst[i % 3] = std::max(worst[i % 3], e);
    }
    low_json["vs_fp32"] = {
        {"time_rel", worst[0]}, {"energy_rel", worst[1]}, {"risk_abs", worst[2]}};
  }
  const inference::ModelInfo& asked = bf16.info();
  if (a.json) {
    result["arch"] = model.info().arch;
    result["threads"] = a.threads;
    result["edges"] = a.edges;
    result["map"] = {a.rows, a.rows};
    result["isa"] = model.info().isa;
    result["precision"] = {
        {"asked", a.precision}, {"used", asked.precision}, {"note", asked.precision_note}};
    if (compare) result[a.precision] = low_json;
    result["max_output_error"] = max_err;
    result["p999_output_error"] = p999_err;
    result["single_edge_s"] = single_s;
    PrintJson(result);
    return;
  }
  std::printf("bench infer: %s, %d x %d map, %d edges, %d thread(s), %s kernels, median of %d\n",
              model.info().arch.c_str(), a.rows, a.rows, a.edges, a.threads,
              model.info().isa.c_str(), a.repeats);
  std::printf("  %-9s %12s %12s %8s\n", "part", "stride ms", "torch ms", "ratio");
  for (const auto& [name, times] : parts) {
    (void)times;
    std::printf("  %-9s %12.2f %12.2f %7.2fx\n", name, 1e3 * result[name]["stride_s"].get<double>(),
                1e3 * result[name]["torch_s"].get<double>(), result[name]["ratio"].get<double>());
  }
  std::printf("  single edge after the map pass: %.2f us per query (stride)\n", 1e6 * single_s);
  std::printf("  outputs vs PyTorch: relative error %.2g (99.9th percentile), %.2g (max)\n",
              p999_err, max_err);
  if (!compare) return;
  std::printf("  precision %s: %s (%s)\n", a.precision.c_str(), asked.precision.c_str(),
              asked.precision_note.c_str());
  std::printf("  %-9s %12s %12s %8s\n", "part", "fp32 ms", (a.precision + " ms").c_str(),
              "speedup");
  for (const char* name : {"map_pass", "head", "total"})
    std::printf("  %-9s %12.2f %12.2f %7.2fx\n", name, 1e3 * low_json[name]["fp32_s"].get<double>(),
                1e3 * low_json[name]["stride_s"].get<double>(),
                low_json[name]["speedup"].get<double>());
  std::printf("  %s vs fp32: risk abs error %.2g, time rel error %.2g, energy rel error %.2g\n",
              a.precision.c_str(), low_json["vs_fp32"]["risk_abs"].get<double>(),
              low_json["vs_fp32"]["time_rel"].get<double>(),
              low_json["vs_fp32"]["energy_rel"].get<double>());
}

}  // namespace

void RegisterInferCommands(CLI::App& root) {
  auto ia = std::make_shared<InferArgs>();
  CLI::App* infer = root.add_subcommand(
      "infer", "Batched motion-cost query: edges [B,6] -> costs [B,3] (s, J, risk)");
  infer->add_option("--weights", ia->weights, "weights file (.safetensors)")->required();
  infer->add_option("--map", ia->map, "map file (.npz)")->required();
  infer
      ->add_option("--edges", ia->edges,
                   "float32 [B,6] .npy: start x,y,yaw, goal x,y,yaw (map frame)")
      ->required();
  infer->add_option("--out", ia->out, "output .npy, float32 [B,3]: time (s), energy (J), risk")
      ->required();
  infer->add_option("--threads", ia->threads, "threads (default 1)");
  infer->add_option("--precision", ia->precision, "dot products: fp32 (default) or bf16")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  infer->add_flag("--json", ia->json, "print a JSON summary");
  infer->callback([ia] { RunInfer(*ia); });

  auto ba = std::make_shared<BenchArgs>();
  CLI::App* bench = BenchCommand(root).add_subcommand(
      "infer", "Cost network: map pass + edge head, stride vs PyTorch in the same run");
  bench->add_option("--arch", ba->arch,
                    "architecture when no --weights (artplanner, artplanner_light, stride_net, "
                    "stride_small, stride_small_padded)");
  bench->add_option("--weights", ba->weights, "weights file (default: random weights of --arch)");
  bench->add_option("--threads", ba->threads, "threads for both (default 1)");
  bench->add_option("--edges", ba->edges, "edges per query (default 50000)");
  bench->add_option("--rows", ba->rows, "map side, cells (default 200)");
  bench->add_option("--repeats", ba->repeats,
                    "timed runs after 2 warm-ups; the median is reported (default 5)");
  bench->add_option("--isa", ba->isa, "force stride's kernels: generic, avx2 or avx512");
  bench
      ->add_option("--precision", ba->precision,
                   "fp32 (default), or bf16: also times bf16 against fp32 in the same run")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  bench->add_flag("--json", ba->json, "print JSON");
  bench->callback([ba] { RunBench(*ba); });
}

}  // namespace stride::app
