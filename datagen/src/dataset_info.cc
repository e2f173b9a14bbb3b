#include "stride/datagen/dataset_info.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <vector>

#include "stride/core/error.h"
#include "stride/datagen/dataset_files.h"
#include "stride/terrain/npz.h"

namespace stride::datagen {
namespace {

namespace fs = std::filesystem;

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - lo);
}

nlohmann::json Quantiles(const std::vector<double>& v) {
  if (v.empty()) return nullptr;
  return {{"p10", Quantile(v, 0.1)},
          {"p50", Quantile(v, 0.5)},
          {"p90", Quantile(v, 0.9)},
          {"min", Quantile(v, 0.0)},
          {"max", Quantile(v, 1.0)}};
}

nlohmann::json Histogram(const std::vector<double>& v, int bins) {
  if (v.empty()) return nullptr;
  const double hi = *std::max_element(v.begin(), v.end());
  const double width = hi > 0 ? hi / bins : 1.0;
  std::vector<std::int64_t> counts(bins, 0);
  for (double x : v) counts[std::min(bins - 1, static_cast<int>(x / width))]++;
  return {{"bin_width", width}, {"counts", counts}};
}

const terrain::NpyArray& Need(const terrain::NpzArrays& a, const std::string& name,
                              const std::string& file) {
  const auto it = a.find(name);
  if (it == a.end()) STRIDE_THROW_INPUT(file << ": chunk has no '" << name << "' array");
  return it->second;
}

}  // namespace

nlohmann::json InspectDataset(const std::string& dir, int num_shards) {
  const std::string manifest_path = dir + "/manifest.json";
  if (!fs::exists(manifest_path))
    STRIDE_THROW_INPUT(dir << ": no manifest.json (not a stride dataset directory)");
  const nlohmann::json m = ReadJsonFile(manifest_path);
  if (m.value("format", "") != "stride-dataset/1")
    STRIDE_THROW_INPUT(manifest_path << ": unknown format '" << m.value("format", "") << "'");
  const std::int64_t planned_chunks = m.at("chunks_planned").get<std::int64_t>();
  const std::vector<std::string> types = m.at("terrain_types").get<std::vector<std::string>>();
  const int trials = m.at("trials").get<int>();

  std::map<std::int64_t, nlohmann::json> listed;
  for (const auto& c : m.at("chunks")) listed[c.at("index").get<std::int64_t>()] = c;

  nlohmann::json bad = nlohmann::json::array();
  std::vector<std::int64_t> verified;
  std::int64_t samples = 0;
  std::array<std::int64_t, 4> outcomes{};
  struct TypeStats {
    std::vector<double> risk, time, energy, difficulty;
  };
  std::map<std::string, TypeStats> per_type;
  std::vector<double> all_time, all_energy;
  // Invalid spawns (redraws per sample): unknown once a verified chunk has no
  // `spawn_redraws` array (made before physics version 2).
  bool redraws_known = true, redraws_saturated = false;
  std::int64_t spawn_redraws = 0, samples_redrawn = 0;
  for (const auto& [index, c] : listed) {
    const std::string file = dir + "/" + c.at("file").get<std::string>();
    if (!fs::exists(file)) {
      bad.push_back({{"chunk", index}, {"problem", "file missing"}});
      continue;
    }
    if (Sha256OfFile(file) != c.at("sha256").get<std::string>()) {
      bad.push_back({{"chunk", index}, {"problem", "sha256 mismatch"}});
      continue;
    }
    const terrain::NpzArrays a = terrain::ReadNpz(file);
    const auto risk = Need(a, "risk", file).ToDoubles();
    const auto time = Need(a, "time", file).ToDoubles();
    const auto energy = Need(a, "energy", file).ToDoubles();
    const auto type = Need(a, "terrain_type", file).ToDoubles();
    const auto difficulty = Need(a, "difficulty", file).ToDoubles();
    const auto outcome = Need(a, "outcome", file).ToDoubles();
    if (risk.size() != static_cast<std::size_t>(c.at("count").get<std::int64_t>()) ||
        outcome.size() != risk.size() * static_cast<std::size_t>(trials)) {
      bad.push_back({{"chunk", index}, {"problem", "array sizes do not match the manifest"}});
      continue;
    }
    std::vector<double> redraws;
    if (const auto it = a.find("spawn_redraws"); it == a.end()) {
      redraws_known = false;
    } else {
      redraws = it->second.ToDoubles();
      if (redraws.size() != risk.size()) {
        bad.push_back({{"chunk", index}, {"problem", "array sizes do not match the manifest"}});
        continue;
      }
    }
    verified.push_back(index);
    for (double r : redraws) {
      spawn_redraws += static_cast<std::int64_t>(r);
      if (r > 0) ++samples_redrawn;
      if (r >= 255) redraws_saturated = true;  // uint8: 255 means 255 or more
    }
    samples += static_cast<std::int64_t>(risk.size());
    for (double o : outcome) ++outcomes[std::clamp(static_cast<int>(o), 0, 3)];
    for (std::size_t k = 0; k < risk.size(); ++k) {
      const auto t = static_cast<std::size_t>(type[k]);
      TypeStats& s = per_type[t < types.size() ? types[t] : "unknown"];
      s.risk.push_back(risk[k]);
      s.difficulty.push_back(difficulty[k]);
      if (!std::isnan(time[k])) {
        s.time.push_back(time[k]);
        s.energy.push_back(energy[k]);
        all_time.push_back(time[k]);
        all_energy.push_back(energy[k]);
      }
    }
  }

  nlohmann::json types_json = nlohmann::json::object();
  constexpr int kBins = 5;
  for (const auto& [name, s] : per_type) {
    double risk_sum = 0;
    for (double r : s.risk) risk_sum += r;
    std::vector<double> bin_sum(kBins, 0), bin_n(kBins, 0);
    for (std::size_t k = 0; k < s.risk.size(); ++k) {
      const int b = std::min(kBins - 1, static_cast<int>(s.difficulty[k] * kBins));
      bin_sum[b] += s.risk[k];
      bin_n[b] += 1;
    }
    nlohmann::json by_difficulty = nlohmann::json::array();
    for (int b = 0; b < kBins; ++b)
      by_difficulty.push_back({{"difficulty", (b + 0.5) / kBins},
                               {"samples", bin_n[b]},
                               {"risk_mean", bin_n[b] > 0 ? nlohmann::json(bin_sum[b] / bin_n[b])
                                                          : nlohmann::json(nullptr)}});
    types_json[name] = {{"samples", s.risk.size()},
                        {"risk_mean", risk_sum / s.risk.size()},
                        {"time", Quantiles(s.time)},
                        {"energy", Quantiles(s.energy)},
                        {"risk_by_difficulty", by_difficulty}};
  }

  nlohmann::json missing = nlohmann::json::array();
  for (std::int64_t c = 0; c < planned_chunks; ++c)
    if (!listed.count(c)) missing.push_back(c);

  nlohmann::json invalid_spawns = nullptr;
  if (redraws_known)
    invalid_spawns = {
        {"redraws", spawn_redraws}, {"samples", samples_redrawn}, {"saturated", redraws_saturated}};
  const nlohmann::json physics_version =
      m.contains("physics_version") ? m["physics_version"] : nlohmann::json(nullptr);

  nlohmann::json report = {{"directory", dir},
                           {"samples_planned", m.at("samples_planned")},
                           {"samples_complete", samples},
                           {"chunks_planned", planned_chunks},
                           {"chunks_complete", verified.size()},
                           {"chunks_missing", missing.size()},
                           {"chunks_bad", bad},
                           {"complete", missing.empty() && bad.empty()},
                           {"verified", bad.empty()},
                           {"trials", trials},
                           {"physics_version", physics_version},
                           {"seed", m.at("seed")},
                           {"config_hash", m.at("config_hash")},
                           {"patch", m.at("patch")},
                           {"outcomes",
                            {{"success", outcomes[0]},
                             {"fall", outcomes[1]},
                             {"timeout", outcomes[2]},
                             {"stuck", outcomes[3]}}},
                           {"time", Quantiles(all_time)},
                           {"energy", Quantiles(all_energy)},
                           {"time_histogram", Histogram(all_time, 20)},
                           {"energy_histogram", Histogram(all_energy, 20)},
                           {"normalization",
                            {{"time_max", m.at("label_stats").at("time_max")},
                             {"energy_max", m.at("label_stats").at("energy_max")}}},
                           {"invalid_spawns", invalid_spawns},
                           {"per_type", types_json}};
  if (num_shards > 0) {
    nlohmann::json shards = nlohmann::json::array();
    for (int s = 0; s < num_shards; ++s) {
      std::int64_t owned = 0, done = 0;
      for (std::int64_t c = s; c < planned_chunks; c += num_shards) {
        ++owned;
        if (std::find(verified.begin(), verified.end(), c) != verified.end()) ++done;
      }
      shards.push_back({{"shard", s}, {"chunks_owned", owned}, {"chunks_done", done}});
    }
    report["shards"] = shards;
  }
  return report;
}

}  // namespace stride::datagen
