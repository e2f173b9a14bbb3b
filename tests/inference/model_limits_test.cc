// CostModel on small weights files built here (no Python): fusion must not
// change a value the graph outputs.

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "stride/core/error.h"
#include "stride/inference/cost_model.h"
#include "stride/inference/safetensors.h"

namespace stride::inference {
namespace {

using nlohmann::json;

// Random tensors for every parameterised node of `arch` (shapes from its
// attributes), and the metadata; no reference check (the engine is the thing
// under test).
SafetensorsFile Build(const json& arch, int patch, int stride, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 0.5f);
  SafetensorsFile f;
  auto add = [&](const std::string& name, std::vector<std::int64_t> shape, float offset = 0.0f) {
    StoredTensor t{"F32", shape, {}};
    t.values.resize(t.Count());
    for (float& v : t.values) v = offset + normal(rng);
    if (offset > 0.0f)
      for (float& v : t.values) v = std::abs(v);
    f.tensors[name] = t;
  };
  for (const char* section : {"map_pass", "edge_head"})
    for (const json& n : arch[section]["nodes"]) {
      const std::string name = n["name"], op = n["op"];
      auto pair = [&](const char* key) {
        return n[key].is_array() ? n[key][0].get<std::int64_t>() : n[key].get<std::int64_t>();
      };
      if (op == "conv2d") {
        add(name + ".weight",
            {n["out_channels"], n["in_channels"], pair("kernel"), pair("kernel")});
        if (n.value("bias", false)) add(name + ".bias", {n["out_channels"]});
      } else if (op == "linear") {
        add(name + ".weight", {n["out_features"], n["in_features"]});
        if (n.value("bias", false)) add(name + ".bias", {n["out_features"]});
      } else if (op == "batchnorm") {
        add(name + ".weight", {n["channels"]}, 1.0f);
        add(name + ".bias", {n["channels"]});
        add(name + ".running_mean", {n["channels"]});
        add(name + ".running_var", {n["channels"]}, 1.0f);
      }
    }
  f.metadata["stride.arch"] = arch.dump();
  f.metadata["stride.input"] = json{{"resolution", 0.1},
                                    {"patch_size", patch},
                                    {"feature_stride", stride},
                                    {"heights", "raw"}}
                                   .dump();
  f.metadata["stride.normalization"] = R"({"time_max":1,"energy_max":1})";
  f.metadata["stride.provenance"] = R"({"source":"model_limits_test"})";
  return f;
}

CostModel::Options NoCheck() {
  CostModel::Options o;
  o.verify_reference = false;
  return o;
}

// A map pass whose output 'c1' also feeds a ReLU and a BatchNorm (dead ends),
// and a head whose time output 't' is the only input of a ReLU (and, in the
// BatchNorm variant, of a BatchNorm) that feeds the energy. Fusing either
// into its producer changed the time output.
json FusionArch(const std::string& after_t) {
  json a = json::parse(R"({"format":"stride.arch/1","name":"fusion",
   "map_pass":{"input":"heights","output":"c1","nodes":[
    {"name":"c1","op":"conv2d","input":"heights","in_channels":1,"out_channels":2,"kernel":3,"bias":true},
    {"name":"d1","op":"dropout","input":"c1"},
    {"name":"r1","op":"relu","input":"d1"},
    {"name":"b1","op":"batchnorm","input":"c1","channels":2}]},
   "edge_head":{"outputs":{"time":"t","energy":"e","risk":"s"},"nodes":[
    {"name":"t","op":"linear","input":"feature","in_features":2,"out_features":1,"bias":true},
    {"name":"after","op":"relu","input":"t"},
    {"name":"e","op":"linear","input":"after","in_features":1,"out_features":1,"bias":true},
    {"name":"rl","op":"linear","input":"feature","in_features":2,"out_features":1,"bias":true},
    {"name":"s","op":"sigmoid","input":"rl"}]}})");
  if (after_t == "leaky_relu") {
    a["edge_head"]["nodes"][1]["op"] = "leaky_relu";
    a["edge_head"]["nodes"][1]["negative_slope"] = 0.2;
  } else if (after_t == "batchnorm") {
    a["edge_head"]["nodes"][1]["op"] = "batchnorm";
    a["edge_head"]["nodes"][1]["channels"] = 1;
  }
  return a;
}

TEST(ModelFusionTest, AGraphOutputKeepsItsValueWhenAnActivationOrBatchNormReadsIt) {
  for (const std::string after : {"relu", "leaky_relu", "batchnorm"}) {
    SCOPED_TRACE(after);
    const SafetensorsFile f = Build(FusionArch(after), 3, 1, 3);
    const CostModel m = CostModel::FromFile(f, "fusion", NoCheck());
    // The unfused result, by hand: features are conv c1 (no activation).
    const int rows = 12, cols = 11;
    std::vector<float> h(rows * cols);
    std::mt19937 rng(5);
    std::normal_distribution<float> normal(0.0f, 1.0f);
    for (float& v : h) v = normal(rng);
    const FeatureMap fm = m.ComputeFeatures({h.data(), rows, cols, 0.1, 0.0, 0.0});
    ASSERT_EQ(fm.rows, rows - 2);
    ASSERT_EQ(fm.cols, cols - 2);
    const auto& w1 = f.tensors.at("c1.weight").values;
    const auto& b1 = f.tensors.at("c1.bias").values;
    int negative_features = 0;
    for (int c = 0; c < 2; ++c)
      for (int u = 0; u < fm.rows; ++u)
        for (int v = 0; v < fm.cols; ++v) {
          double want = b1[c];
          for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) want += w1[c * 9 + a * 3 + b] * h[(u + a) * cols + v + b];
          negative_features += want < 0.0;
          ASSERT_NEAR(fm.At(c, u, v), want, 1e-4) << c << " " << u << " " << v;
        }
    EXPECT_GT(negative_features, 0);
    // Head: time = t(feature), energy = e(after(time)).
    std::vector<float> edges;
    for (int i = 0; i < 40; ++i)
      edges.insert(edges.end(), {0.1f * (i % 12), 0.1f * (i / 4 % 11), 0.3f, 0.5f, 0.2f, -1.0f});
    const std::vector<float> out = m.QueryEdges(fm, edges, true);
    const auto& wt = f.tensors.at("t.weight").values;
    const auto& bt = f.tensors.at("t.bias").values;
    const auto& we = f.tensors.at("e.weight").values;
    const auto& be = f.tensors.at("e.bias").values;
    int negative_times = 0;
    for (int i = 0; i < 40; ++i) {
      const auto [u, v] = m.FeatureIndex(fm, edges[6 * i], edges[6 * i + 1]);
      const double t = bt[0] + wt[0] * fm.At(0, u, v) + wt[1] * fm.At(1, u, v);
      double a = t > 0.0 ? t : after == "leaky_relu" ? 0.2 * t : 0.0;
      if (after == "batchnorm") {
        const auto& g = f.tensors.at("after.weight").values;
        const auto& b = f.tensors.at("after.bias").values;
        const auto& mu = f.tensors.at("after.running_mean").values;
        const auto& var = f.tensors.at("after.running_var").values;
        a = (t - mu[0]) / std::sqrt(var[0] + 1e-5) * g[0] + b[0];
      }
      negative_times += t < 0.0;
      EXPECT_NEAR(out[3 * i], t, 1e-4) << i;
      EXPECT_NEAR(out[3 * i + 1], be[0] + we[0] * a, 1e-4) << i;
    }
    EXPECT_GT(negative_times, 0);  // the case fusion got wrong
  }
}

}  // namespace
}  // namespace stride::inference
