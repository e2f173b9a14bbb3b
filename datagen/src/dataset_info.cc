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

// Values are finite and >= 0 (CheckLabels).
nlohmann::json Histogram(const std::vector<double>& v, int bins) {
  if (v.empty()) return nullptr;
  const double hi = *std::max_element(v.begin(), v.end());
  const double width = hi > 0 ? hi / bins : 1.0;
  std::vector<std::int64_t> counts(bins, 0);
  for (double x : v)
    counts[static_cast<int>(std::clamp(width > 0 ? x / width : 0.0, 0.0, bins - 1.0))]++;
  return {{"bin_width", width}, {"counts", counts}};
}

const terrain::NpyArray& Need(const terrain::NpzArrays& a, const std::string& name,
                              const std::string& file) {
  const auto it = a.find(name);
  if (it == a.end()) STRIDE_THROW_INPUT(file << ": chunk has no '" << name << "' array");
  return it->second;
}

// The manifest's fields, type- and range-checked: a manifest from elsewhere
// is an InputError naming the key, never a JSON library exception.
const nlohmann::json& Field(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key))
    STRIDE_THROW_INPUT(where << ": missing '" << key << "'");
  return j[key];
}

std::int64_t IntField(const nlohmann::json& j, const char* key, const std::string& where,
                      std::int64_t lo, std::int64_t hi) {
  const nlohmann::json& v = Field(j, key, where);
  const bool ok = v.is_number_integer() &&
                  (v.is_number_unsigned()
                       ? v.get<std::uint64_t>() <= static_cast<std::uint64_t>(hi)
                       : v.get<std::int64_t>() >= lo && v.get<std::int64_t>() <= hi);
  if (!ok)
    STRIDE_THROW_INPUT(where << ": '" << key << "' must be an integer in [" << lo << ", " << hi
                             << "], got " << v.dump());
  return v.get<std::int64_t>();
}

std::string StringField(const nlohmann::json& j, const char* key, const std::string& where) {
  const nlohmann::json& v = Field(j, key, where);
  if (!v.is_string()) STRIDE_THROW_INPUT(where << ": '" << key << "' must be a string");
  return v.get<std::string>();
}

bool IsCount(double x, double max) { return x >= 0 && x <= max && x == std::floor(x); }

// A chunk's labels as datagen writes them: one per sample (outcomes: one per
// trial), risk and difficulty in [0, 1], time and energy both NaN (no
// success) or both finite and >= 0, outcome codes 0..3, counts >= 0.
bool CheckLabels(const std::vector<double>& risk, const std::vector<double>& time,
                 const std::vector<double>& energy, const std::vector<double>& type,
                 const std::vector<double>& difficulty, const std::vector<double>& outcome,
                 const std::vector<double>* redraws, std::size_t count, std::size_t trials) {
  if (risk.size() != count || time.size() != count || energy.size() != count ||
      type.size() != count || difficulty.size() != count || outcome.size() != count * trials ||
      (redraws != nullptr && redraws->size() != count))
    return false;
  for (std::size_t k = 0; k < count; ++k) {
    if (!(risk[k] >= 0 && risk[k] <= 1) || !(difficulty[k] >= 0 && difficulty[k] <= 1) ||
        !IsCount(type[k], 1e9) || std::isnan(time[k]) != std::isnan(energy[k]))
      return false;
    if (!std::isnan(time[k]) && !(time[k] >= 0 && energy[k] >= 0 && std::isfinite(time[k]) &&
                                  std::isfinite(energy[k])))
      return false;
    if (redraws != nullptr && !IsCount((*redraws)[k], 1e9)) return false;
  }
  for (double o : outcome)
    if (!IsCount(o, 3)) return false;
  return true;
}

}  // namespace

nlohmann::json InspectDataset(const std::string& dir, int num_shards) {
  const std::string manifest_path = dir + "/manifest.json";
  if (!fs::exists(manifest_path))
    STRIDE_THROW_INPUT(dir << ": no manifest.json (not a stride dataset directory)");
  const nlohmann::json m = ReadJsonFile(manifest_path);
  const std::string& where = manifest_path;
  if (!m.is_object() || !m.contains("format") || m["format"] != "stride-dataset/1")
    STRIDE_THROW_INPUT(where << ": unknown format "
                             << (m.is_object() && m.contains("format") ? m["format"].dump()
                                                                       : "(none)")
                             << " (expected \"stride-dataset/1\")");
  // Bounds: datagen's own (samples <= 1e12, chunk_size <= 1e6, trials <= 255).
  constexpr std::int64_t kMaxChunks = 1'000'000'000'000LL;
  const std::int64_t planned_chunks = IntField(m, "chunks_planned", where, 0, kMaxChunks);
  std::vector<std::string> types;
  if (!Field(m, "terrain_types", where).is_array())
    STRIDE_THROW_INPUT(where << ": 'terrain_types' must be a list of names");
  for (const auto& t : m["terrain_types"]) {
    if (!t.is_string()) STRIDE_THROW_INPUT(where << ": 'terrain_types' must be a list of names");
    types.push_back(t.get<std::string>());
  }
  const int trials = static_cast<int>(IntField(m, "trials", where, 1, 255));
  for (const char* key : {"samples_planned", "seed", "config_hash", "patch"}) Field(m, key, where);
  const nlohmann::json& label_stats = Field(m, "label_stats", where);
  const std::string stats_where = where + ": label_stats";
  Field(label_stats, "time_max", stats_where);
  Field(label_stats, "energy_max", stats_where);

  std::map<std::int64_t, nlohmann::json> listed;
  if (!Field(m, "chunks", where).is_array())
    STRIDE_THROW_INPUT(where << ": 'chunks' must be a list");
  for (const auto& c : m["chunks"]) {
    const std::string cw = where + ": chunks[" + std::to_string(listed.size()) + "]";
    const std::int64_t index = IntField(c, "index", cw, 0, kMaxChunks);
    // Only the chunk's own name: a manifest cannot make `dataset info` read
    // (and hash) files outside the dataset.
    if (StringField(c, "file", cw) != ChunkFileName(index))
      STRIDE_THROW_INPUT(cw << ": 'file' must be \"" << ChunkFileName(index) << "\"");
    StringField(c, "sha256", cw);
    IntField(c, "count", cw, 0, 1'000'000);
    listed[index] = c;
  }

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
    if (Sha256OfFile(file) != c["sha256"].get<std::string>()) {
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
    std::vector<double> redraws;
    const auto redraws_it = a.find("spawn_redraws");
    if (redraws_it == a.end()) {
      redraws_known = false;
    } else {
      redraws = redraws_it->second.ToDoubles();
    }
    if (!CheckLabels(risk, time, energy, type, difficulty, outcome,
                     redraws_it == a.end() ? nullptr : &redraws,
                     static_cast<std::size_t>(c["count"].get<std::int64_t>()),
                     static_cast<std::size_t>(trials))) {
      bad.push_back(
          {{"chunk", index}, {"problem", "array sizes or values do not match the manifest"}});
      continue;
    }
    verified.push_back(index);
    for (double r : redraws) {
      spawn_redraws += static_cast<std::int64_t>(r);
      if (r > 0) ++samples_redrawn;
      if (r >= 255) redraws_saturated = true;  // uint8: 255 means 255 or more
    }
    samples += static_cast<std::int64_t>(risk.size());
    for (double o : outcome) ++outcomes[static_cast<int>(o)];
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

  // Counted from the listed chunks, not by walking every planned one (a
  // manifest may plan 10^12).
  std::int64_t missing = planned_chunks;
  for (const auto& [index, c] : listed)
    if (index < planned_chunks) --missing;

  nlohmann::json invalid_spawns = nullptr;
  if (redraws_known)
    invalid_spawns = {
        {"redraws", spawn_redraws},
        {"samples", samples_redrawn},
        {"saturated", redraws_saturated},
        // Samples no draw of which settled (labelled at the last, from the records).
        {"unsettled", m.contains("label_stats") && m["label_stats"].is_object()
                          ? m["label_stats"].value("samples_unsettled", std::int64_t{0})
                          : std::int64_t{0}}};
  const nlohmann::json physics_version =
      m.contains("physics_version") ? m["physics_version"] : nlohmann::json(nullptr);

  nlohmann::json report = {{"directory", dir},
                           {"samples_planned", m["samples_planned"]},
                           {"samples_complete", samples},
                           {"chunks_planned", planned_chunks},
                           {"chunks_complete", verified.size()},
                           {"chunks_missing", missing},
                           {"chunks_bad", bad},
                           {"complete", missing == 0 && bad.empty()},
                           {"verified", bad.empty()},
                           {"trials", trials},
                           {"physics_version", physics_version},
                           {"seed", m["seed"]},
                           {"config_hash", m["config_hash"]},
                           {"patch", m["patch"]},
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
                            {{"time_max", label_stats["time_max"]},
                             {"energy_max", label_stats["energy_max"]}}},
                           {"invalid_spawns", invalid_spawns},
                           {"per_type", types_json}};
  if (num_shards > 0) {
    nlohmann::json shards = nlohmann::json::array();
    for (int s = 0; s < num_shards; ++s) {
      // Shard s owns chunks s, s + S, ... below planned_chunks.
      const std::int64_t owned = planned_chunks > s ? (planned_chunks - 1 - s) / num_shards + 1 : 0;
      std::int64_t done = 0;
      for (std::int64_t c : verified)
        if (c < planned_chunks && c % num_shards == s) ++done;
      shards.push_back({{"shard", s}, {"chunks_owned", owned}, {"chunks_done", done}});
    }
    report["shards"] = shards;
  }
  return report;
}

}  // namespace stride::datagen
