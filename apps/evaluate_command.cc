// `stride evaluate`: the C++ engine on a dataset's patches, against the labels
// and against a distance-only baseline (issue: training and shipped weights).

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numbers>

#include "commands.h"
#include "stride/core/error.h"
#include "stride/core/progress.h"
#include "stride/core/statistics.h"
#include "stride/datagen/dataset_files.h"
#include "stride/inference/cost_model.h"
#include "stride/terrain/npz.h"

namespace stride::app {
namespace {

struct EvaluateArgs {
  std::string weights, data, train, predictions;
  int threads{2};
  std::string precision{"fp32"};
  bool json{false};
};

struct Sample {
  double time{0}, energy{0}, risk{0};        // labels (time, energy NaN without success)
  double p_time{0}, p_energy{0}, p_risk{0};  // network
  double distance{0}, turn{0};               // for the baseline
  double b_time{0}, b_energy{0}, b_risk{0};
  std::string type;
};

double R2(const std::vector<std::pair<double, double>>& v) {  // (truth, prediction)
  if (v.size() < 2) return NAN;
  double mean = 0;
  for (const auto& [t, p] : v) mean += t;
  mean /= v.size();
  double ss_res = 0, ss_tot = 0;
  for (const auto& [t, p] : v) ss_res += (t - p) * (t - p), ss_tot += (t - mean) * (t - mean);
  return ss_tot > 0 ? 1 - ss_res / ss_tot : NAN;
}

// Expected calibration error of predicted risk over 10 equal-width bins:
// the sample-weighted mean of |mean predicted - mean observed risk| per bin.
double CalibrationError(const std::vector<std::pair<double, double>>& predicted_observed) {
  if (predicted_observed.empty()) return NAN;
  std::array<double, 10> n{}, p{}, o{};
  for (const auto& [pred, obs] : predicted_observed) {
    const int b = std::clamp(static_cast<int>(pred * 10.0), 0, 9);
    n[b] += 1, p[b] += pred, o[b] += obs;
  }
  double ece = 0;
  for (int b = 0; b < 10; ++b)
    if (n[b] > 0) ece += std::abs(p[b] - o[b]) / static_cast<double>(predicted_observed.size());
  return ece;
}

nlohmann::json Metrics(const std::vector<const Sample*>& s, bool baseline) {
  std::vector<std::pair<double, bool>> roc;
  std::vector<std::pair<double, double>> time, energy, calibration;
  double brier = 0;
  for (const Sample* x : s) {
    const double r = baseline ? x->b_risk : x->p_risk;
    roc.emplace_back(r, x->risk > 0.5);
    calibration.emplace_back(r, x->risk);
    brier += (r - x->risk) * (r - x->risk);
    if (!std::isnan(x->time)) {
      time.emplace_back(x->time, baseline ? x->b_time : x->p_time);
      energy.emplace_back(x->energy, baseline ? x->b_energy : x->p_energy);
    }
  }
  const auto num = [](double v) {
    return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v);
  };
  return {{"samples", s.size()},
          {"risk_auroc", num(Auroc(roc))},
          {"risk_brier", s.empty() ? nlohmann::json(nullptr) : nlohmann::json(brier / s.size())},
          {"risk_ece", num(CalibrationError(calibration))},
          {"time_r2", num(R2(time))},
          {"energy_r2", num(R2(energy))}};
}

// The distance-and-turn baseline: least squares of each label on
// [1, distance, |turn|, distance^2, distance*|turn|, turn^2], fitted on
// `fit_on` (the training data), applied to `samples`; risk clipped to [0, 1].
void FitBaseline(const std::vector<Sample>& fit_on, std::vector<Sample>& samples) {
  const auto row = [](const Sample& x) {
    Eigen::Matrix<double, 6, 1> r;
    r << 1, x.distance, x.turn, x.distance * x.distance, x.distance * x.turn, x.turn * x.turn;
    return r;
  };
  const auto fit = [&](auto label, bool need_success) {
    Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Identity() * 1e-9;
    Eigen::Matrix<double, 6, 1> atb = Eigen::Matrix<double, 6, 1>::Zero();
    for (const auto& x : fit_on) {
      if (need_success && std::isnan(x.time)) continue;
      const auto r = row(x);
      ata += r * r.transpose();
      atb += r * label(x);
    }
    return Eigen::Matrix<double, 6, 1>(ata.ldlt().solve(atb));
  };
  const auto wt = fit([](const Sample& x) { return x.time; }, true);
  const auto we = fit([](const Sample& x) { return x.energy; }, true);
  const auto wr = fit([](const Sample& x) { return x.risk; }, false);
  for (auto& x : samples) {
    const auto r = row(x);
    x.b_time = r.dot(wt);
    x.b_energy = r.dot(we);
    x.b_risk = std::clamp(r.dot(wr), 0.0, 1.0);
  }
}

// The samples of a dataset's listed chunks (each checked against its
// sha256): labels, distance and turn, and with a model its predictions.
std::vector<Sample> ReadSamples(const std::string& dir, const nlohmann::json& manifest,
                                const inference::CostModel* model, ProgressReporter* progress) {
  const auto types = manifest.at("terrain_types").get<std::vector<std::string>>();
  const int P = manifest.at("patch").at("size").get<int>();
  std::vector<Sample> samples;
  inference::Workspace workspace;
  for (const auto& c : manifest.at("chunks")) {
    const std::string file = dir + "/" + c.at("file").get<std::string>();
    if (!std::filesystem::exists(file))
      STRIDE_THROW_INPUT(file << ": chunk listed in the manifest is missing");
    if (datagen::Sha256OfFile(file) != c.at("sha256").get<std::string>())
      STRIDE_THROW_INPUT(file << ": sha256 does not match the manifest (corrupt chunk)");
    const terrain::NpzArrays arr = terrain::ReadNpz(file);
    const auto need = [&](const char* name) -> const terrain::NpyArray& {
      const auto it = arr.find(name);
      if (it == arr.end()) STRIDE_THROW_INPUT(file << ": chunk has no '" << name << "' array");
      return it->second;
    };
    const auto patches = need("patch").ToFloats();
    const auto start = need("start").ToFloats(), goal = need("goal").ToFloats();
    const auto time = need("time").ToDoubles(), energy = need("energy").ToDoubles(),
               risk = need("risk").ToDoubles();
    const auto type = need("terrain_type").ToDoubles();
    const std::size_t n = risk.size();
    if (patches.size() != n * P * P)
      STRIDE_THROW_INPUT(file << ": patch array does not hold " << n << " x " << P << " x " << P);
    for (std::size_t k = 0; k < n; ++k) {
      const float edge[6] = {0.0f,
                             0.0f,
                             start[3 * k + 2],
                             goal[3 * k] - start[3 * k],
                             goal[3 * k + 1] - start[3 * k + 1],
                             goal[3 * k + 2]};
      Sample s;
      if (model != nullptr) {
        // The patch as a map of its own: its single feature serves the start.
        inference::MapView view{&patches[k * P * P], P, P, model->info().resolution, 0.0, 0.0};
        const inference::FeatureMap f = model->ComputeFeatures(view, &workspace);
        float out[3];
        model->QueryEdges(f, edge, 1, out, false, &workspace);
        s.p_time = out[0];
        s.p_energy = out[1];
        s.p_risk = out[2];
      }
      s.time = time[k];
      s.energy = energy[k];
      s.risk = risk[k];
      s.distance = std::hypot(edge[3], edge[4]);
      s.turn = std::abs(inference::WrapAngle(goal[3 * k + 2] - start[3 * k + 2]));
      const auto t = static_cast<std::size_t>(type[k]);
      s.type = t < types.size() ? types[t] : "unknown";
      samples.push_back(s);
      if (progress != nullptr) progress->Advance();
    }
  }
  return samples;
}

// The network's labels for motions on flat ground, from a flat patch: what
// a planner on a floor must see as safe.
nlohmann::json FlatMotions(const inference::CostModel& model) {
  const int P = model.info().patch_size;
  const std::vector<float> flat(static_cast<std::size_t>(P) * P, 0.0f);
  inference::Workspace workspace;
  const inference::MapView view{flat.data(), P, P, model.info().resolution, 0.0, 0.0};
  const inference::FeatureMap f = model.ComputeFeatures(view, &workspace);
  const double pi = std::numbers::pi;
  const std::vector<std::pair<const char*, std::array<double, 3>>> motions = {
      {"straight 0.25 m", {0.25, 0.0, 0.0}},
      {"straight 0.5 m", {0.5, 0.0, 0.0}},
      {"sideways 0.5 m", {0.0, 0.5, 0.0}},
      {"turn 90 deg", {0.0, 0.0, 0.5 * pi}},
      {"turn 180 deg", {0.0, 0.0, pi}}};
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [name, g] : motions) {
    const float edge[6] = {0.0f,
                           0.0f,
                           0.0f,
                           static_cast<float>(g[0]),
                           static_cast<float>(g[1]),
                           static_cast<float>(g[2])};
    float r[3];
    model.QueryEdges(f, edge, 1, r, false, &workspace);
    out.push_back({{"motion", name}, {"time", r[0]}, {"energy", r[1]}, {"risk", r[2]}});
  }
  return out;
}

void Run(const EvaluateArgs& a) {
  inference::CostModel::Options mo;
  mo.num_threads = a.threads;
  mo.precision = a.precision;
  const inference::CostModel model = inference::CostModel::Load(a.weights, mo);
  const auto& info = model.info();
  const nlohmann::json manifest = datagen::ReadJsonFile(a.data + "/manifest.json");
  const auto& patch = manifest.at("patch");
  if (patch.at("size").get<int>() != info.patch_size ||
      patch.at("feature_stride").get<int>() != info.feature_stride)
    STRIDE_THROW_INPUT(a.data << ": patches are " << patch.at("size") << " cells at stride "
                              << patch.at("feature_stride") << "; " << a.weights
                              << " has a receptive field of " << info.patch_size << " at stride "
                              << info.feature_stride);
  if (std::abs(patch.at("resolution").get<double>() - info.resolution) > 1e-9)
    STRIDE_THROW_INPUT(a.data << ": resolution " << patch.at("resolution") << " m differs from the "
                              << info.resolution << " m " << a.weights << " was trained for");
  if (!manifest.value("complete", false))
    STRIDE_THROW_INPUT(
        a.data << ": the dataset is incomplete (" << manifest.value("samples_completed", 0)
               << " of " << manifest.value("samples_planned", 0) << " samples); finish it first");
  ProgressReporter progress("evaluate", "samples",
                            manifest.at("samples_completed").get<std::int64_t>());
  progress.set_quiet(a.json);
  std::vector<Sample> samples = ReadSamples(a.data, manifest, &model, &progress);
  progress.Finish();
  if (samples.empty()) STRIDE_THROW_INPUT(a.data << ": no samples");
  if (!a.predictions.empty()) {
    std::vector<float> p;
    p.reserve(3 * samples.size());
    for (const auto& s : samples)
      p.insert(p.end(), {static_cast<float>(s.p_time), static_cast<float>(s.p_energy),
                         static_cast<float>(s.p_risk)});
    terrain::WriteNpy(a.predictions,
                      terrain::NpyArray::From(terrain::DType::kFloat32, {samples.size(), 3}, p.data()));
  }
  // The baseline learns from the training data (labels only, any chunks
  // complete so far); without it, from the data it is scored on, which flatters it.
  std::vector<Sample> train;
  if (!a.train.empty()) {
    train =
        ReadSamples(a.train, datagen::ReadJsonFile(a.train + "/manifest.json"), nullptr, nullptr);
    if (train.empty()) STRIDE_THROW_INPUT(a.train << ": no samples to fit the baseline on");
  }
  FitBaseline(a.train.empty() ? samples : train, samples);
  std::vector<const Sample*> all;
  std::map<std::string, std::vector<const Sample*>> by_type;
  for (const auto& s : samples) all.push_back(&s), by_type[s.type].push_back(&s);
  nlohmann::json out = Metrics(all, false);
  nlohmann::json per_type = nlohmann::json::object(), base_per_type = nlohmann::json::object();
  for (const auto& [t, v] : by_type)
    per_type[t] = Metrics(v, false), base_per_type[t] = Metrics(v, true);
  out["per_type"] = per_type;
  out["baseline"] = Metrics(all, true);
  out["baseline"]["per_type"] = base_per_type;
  out["baseline"]["fitted_on"] = a.train.empty() ? "evaluated data" : a.train;
  out["baseline"]["fitted_samples"] = a.train.empty() ? samples.size() : train.size();
  out["flat_motions"] = FlatMotions(model);
  out["precision"] = {{"asked", a.precision},
                      {"used", model.info().precision},
                      {"note", model.info().precision_note}};
  if (a.json) {
    PrintJson(out);
    return;
  }
  const auto f = [](const nlohmann::json& v) {
    char b[16];
    if (v.is_null()) return std::string("   -  ");
    std::snprintf(b, sizeof(b), "%6.3f", v.get<double>());
    return std::string(b);
  };
  std::printf("%s on %s: %zu samples (network | distance-and-turn baseline, fitted on %s)\n",
              a.weights.c_str(), a.data.c_str(), samples.size(),
              a.train.empty() ? "the evaluated data: pass --train" : a.train.c_str());
  std::printf("  %-16s %7s %15s %15s %15s %15s %15s\n", "type", "samples", "risk AUROC", "risk ECE",
              "risk Brier", "time R2", "energy R2");
  const auto line = [&](const std::string& name, const nlohmann::json& m, const nlohmann::json& b) {
    std::printf("  %-16s %7lld %s | %s %s | %s %s | %s %s | %s %s | %s\n", name.c_str(),
                static_cast<long long>(m["samples"].get<std::int64_t>()),
                f(m["risk_auroc"]).c_str(), f(b["risk_auroc"]).c_str(), f(m["risk_ece"]).c_str(),
                f(b["risk_ece"]).c_str(), f(m["risk_brier"]).c_str(), f(b["risk_brier"]).c_str(),
                f(m["time_r2"]).c_str(), f(b["time_r2"]).c_str(), f(m["energy_r2"]).c_str(),
                f(b["energy_r2"]).c_str());
  };
  line("all", out, out["baseline"]);
  for (const auto& [t, v] : by_type) line(t, per_type[t], base_per_type[t]);
  std::printf("flat ground, the network's prediction\n  %-16s %8s %10s %7s\n", "motion", "time s",
              "energy J", "risk");
  for (const auto& m : out["flat_motions"])
    std::printf("  %-16s %8.2f %10.1f %7.3f\n", m["motion"].get<std::string>().c_str(),
                m["time"].get<double>(), m["energy"].get<double>(), m["risk"].get<double>());
}

}  // namespace

void RegisterEvaluateCommand(CLI::App& root) {
  auto a = std::make_shared<EvaluateArgs>();
  CLI::App* cmd =
      root.add_subcommand("evaluate",
                          "Score weights on a dataset: risk AUROC, calibration (ECE) and Brier, "
                          "time and energy R2, per terrain type, against a distance-and-turn "
                          "baseline; the network's costs of flat-ground motions");
  cmd->add_option("--weights", a->weights, "Cost network weights (.safetensors)")->required();
  cmd->add_option("--data", a->data,
                  "Dataset directory (held-out data: a seed and terrains never trained on)")
      ->required();
  cmd->add_option("--train", a->train,
                  "Training dataset the distance-and-turn baseline is fitted on (labels only; "
                  "default: the evaluated data, which flatters the baseline)");
  cmd->add_option("--predictions", a->predictions,
                  "Also write the network's predictions here (.npy float32 [n, 3]: time s, energy "
                  "J, risk; in the dataset's sample order)");
  cmd->add_option("--threads", a->threads, "Engine threads")->capture_default_str();
  cmd->add_option("--precision", a->precision, "Engine dot products: fp32 (default) or bf16")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  cmd->add_flag("--json", a->json, "Print the result as JSON");
  cmd->callback([a] { Run(*a); });
}

}  // namespace stride::app
