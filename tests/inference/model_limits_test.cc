// CostModel on small weights files built here (no Python): fusion must not
// change a value the graph outputs, and hostile files (overflowing geometry,
// fractional integers, unbounded work, non-finite folded BatchNorm, duplicate
// keys, a wrong feature_offset) are InputErrors naming the tensor or key.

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
  f.metadata["stride.input"] = json{
      {"resolution", 0.1},
      {"patch_size", patch},
      {"feature_stride", stride},
      {"heights", "raw"}}.dump();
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

// ---- Hostile files --------------------------------------------------------------

// A small valid net: conv 3x3, pool 2, conv 2x2; head over the feature.
json SmallArch() {
  return json::parse(R"({"format":"stride.arch/1","name":"small",
   "map_pass":{"input":"heights","output":"c2","nodes":[
    {"name":"c1","op":"conv2d","input":"heights","in_channels":1,"out_channels":4,"kernel":3,"bias":true},
    {"name":"bn","op":"batchnorm","input":"c1","channels":4},
    {"name":"r","op":"relu","input":"bn"},
    {"name":"p","op":"maxpool2d","input":"r","kernel":2},
    {"name":"c2","op":"conv2d","input":"p","in_channels":4,"out_channels":3,"kernel":2}]},
   "edge_head":{"outputs":{"time":"o","energy":"o","risk":"s"},"nodes":[
    {"name":"o","op":"linear","input":"feature","in_features":3,"out_features":1,"bias":true},
    {"name":"s","op":"sigmoid","input":"o"}]}})");
}

// Loads `f` and expects an InputError whose message contains every one of `parts`.
void ExpectError(const SafetensorsFile& f, const std::vector<std::string>& parts,
                 const CostModel::Options& options = NoCheck()) {
  try {
    CostModel::FromFile(f, "hostile.safetensors", options);
    FAIL() << "loaded; expected an error containing '" << parts[0] << "'";
  } catch (const InputError& e) {
    for (const std::string& part : parts)
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

SafetensorsFile EditArch(SafetensorsFile f, const std::function<void(json&)>& edit) {
  json a = json::parse(f.metadata["stride.arch"]);
  edit(a);
  f.metadata["stride.arch"] = a.dump();
  return f;
}

SafetensorsFile WithInput(SafetensorsFile f, const std::string& key, const json& value) {
  json in = json::parse(f.metadata["stride.input"]);
  in[key] = value;
  f.metadata["stride.input"] = in.dump();
  return f;
}

TEST(ModelLimitsTest, TheSmallNetLoads) {
  EXPECT_NO_THROW(CostModel::FromFile(Build(SmallArch(), 6, 2), "small", NoCheck()));
  EXPECT_NO_THROW(CostModel::FromFile(WithInput(Build(SmallArch(), 6, 2), "feature_offset", 0), "s",
                                      NoCheck()));
}

TEST(ModelLimitsTest, GeometryThatOverflowsIntIsAnErrorNamingTheLayer) {
  // Four pools of stride 255: the stride reaches 255^4 > 2^31.
  json a = SmallArch();
  json& nodes = a["map_pass"]["nodes"];
  nodes = json::array({nodes[0]});
  std::string last = "c1";
  for (int i = 0; i < 4; ++i) {
    const std::string name = std::string(1, 'p') + static_cast<char>('0' + i);
    nodes.push_back({{"name", name}, {"op", "maxpool2d"}, {"input", last}, {"kernel", 255}});
    last = name;
  }
  a["map_pass"]["output"] = last;
  a["edge_head"]["nodes"][0]["in_features"] = 4;
  ExpectError(Build(a, 1, 1), {"map_pass node 'p2'", "exceeds 65536 cells"});
}

TEST(ModelLimitsTest, IntegersMustBeIntegers) {
  const SafetensorsFile f = Build(SmallArch(), 6, 2);
  ExpectError(WithInput(f, "patch_size", 6.7), {"'patch_size' must be an integer", "6.7"});
  ExpectError(WithInput(f, "patch_size", 6.0), {"'patch_size' must be an integer"});
  ExpectError(WithInput(f, "patch_size", 3e9), {"'patch_size' must be an integer"});
  ExpectError(WithInput(f, "patch_size", 4294967302LL), {"'patch_size' must be an integer"});
  ExpectError(WithInput(f, "feature_stride", 2.5), {"'feature_stride' must be an integer"});
  ExpectError(WithInput(f, "feature_offset", 0.5), {"'feature_offset' must be an integer"});
  // Attributes of stride.arch: 2^32 + 3 must not wrap to 3.
  ExpectError(EditArch(f, [](json& a) { a["map_pass"]["nodes"][0]["kernel"] = 4294967299LL; }),
              {"node 'c1'", "'kernel' must be in [1, 255]"});
  ExpectError(EditArch(f, [](json& a) { a["map_pass"]["nodes"][0]["kernel"] = 2.5; }),
              {"node 'c1'", "'kernel' must be an integer"});
  ExpectError(
      EditArch(f, [](json& a) { a["map_pass"]["nodes"][0]["out_channels"] = 4294967300LL; }),
      {"node 'c1'", "'out_channels' must be in"});
  ExpectError(EditArch(f,
                       [](json& a) {
                         a["map_pass"]["nodes"][2]["op"] = "leaky_relu";
                         a["map_pass"]["nodes"][2]["negative_slope"] = 1e300;
                       }),
              {"node 'r'", "'negative_slope'"});
}

TEST(ModelLimitsTest, FeatureOffsetMustMatchTheGraph) {
  ExpectError(WithInput(Build(SmallArch(), 6, 2), "feature_offset", 1),
              {"stride.input", "'feature_offset' is 1", "starts at cell 0"});
  json a = SmallArch();
  a["map_pass"]["nodes"][0]["padding"] = 1;  // the first window starts at cell -1
  EXPECT_NO_THROW(
      CostModel::FromFile(WithInput(Build(a, 6, 2), "feature_offset", -1), "padded", NoCheck()));
  ExpectError(WithInput(Build(a, 6, 2), "feature_offset", 0), {"'feature_offset' is 0"});
}

TEST(ModelLimitsTest, DuplicateKeysAreRefusedInEveryJsonMetadata) {
  SafetensorsFile f = Build(SmallArch(), 6, 2);
  std::string arch = f.metadata["stride.arch"];
  arch.insert(1, R"("name":"other",)");
  f.metadata["stride.arch"] = arch;
  ExpectError(f, {"stride.arch", "duplicate key 'name'"});
  f = Build(SmallArch(), 6, 2);
  f.metadata["stride.input"] = R"({"resolution":0.1,"patch_size":6,"feature_stride":2,)"
                               R"("heights":"raw","patch_size":7})";
  ExpectError(f, {"stride.input", "duplicate key 'patch_size'"});
  f = Build(SmallArch(), 6, 2);
  std::string nested = f.metadata["stride.arch"];
  const std::string bias = R"("bias":true)";
  nested.replace(nested.find(bias), bias.size(), R"("bias":true,"bias":false)");
  f.metadata["stride.arch"] = nested;
  ExpectError(f, {"stride.arch", "duplicate key 'bias'"});
}

TEST(ModelLimitsTest, FoldedBatchNormMustBeFinite) {
  SafetensorsFile f = Build(SmallArch(), 6, 2);
  f.tensors["bn.running_var"].values[1] = 0.0f;
  ExpectError(EditArch(f, [](json& a) { a["map_pass"]["nodes"][1]["eps"] = 1e-300; }),
              {"node 'bn'", "folded BatchNorm of channel 1 is not finite"});
  // A finite scale whose product with the convolution's weights overflows.
  f.tensors["c1.weight"].values[9] = 1e30f;  // channel 1
  ExpectError(EditArch(f, [](json& a) { a["map_pass"]["nodes"][1]["eps"] = 1e-20; }),
              {"node 'bn'", "folding it into 'c1'", "channel 1"});
}

TEST(ModelLimitsTest, TheMapPassWorkAndMemoryAreCapped) {
  // 1024 -> 1024 channels of 3 x 3: ~4.9 TFLOP on the 512 x 512 reference map.
  json a = json::parse(R"({"format":"stride.arch/1","name":"heavy",
   "map_pass":{"input":"heights","output":"c2","nodes":[
    {"name":"c1","op":"conv2d","input":"heights","in_channels":1,"out_channels":1024,"kernel":3},
    {"name":"c2","op":"conv2d","input":"c1","in_channels":1024,"out_channels":1024,"kernel":3}]},
   "edge_head":{"outputs":{"time":"o","energy":"o","risk":"o"},"nodes":[
    {"name":"o","op":"linear","input":"feature","in_features":1024,"out_features":1}]}})");
  ExpectError(Build(a, 5, 1), {"GFLOP", "per map pass on a 512 x 512 map", "4000 GFLOP"});
  // 12000 channels of 1 x 1: ~12.6 GB of activations on that map, few FLOPs.
  a["map_pass"]["nodes"] = json::parse(
      R"([{"name":"c1","op":"conv2d","input":"heights","in_channels":1,"out_channels":12000,"kernel":1}])");
  a["map_pass"]["output"] = "c1";
  a["edge_head"]["nodes"][0]["in_features"] = 12000;
  ExpectError(Build(a, 1, 1), {"GB per map pass", "8 GB"});
}

TEST(ModelLimitsTest, TheSelfCheckIsPricedBeforeItRuns) {
  // 256 -> 256 channels of 3 x 3 (~1.2 MFLOP per cell) on a 220 x 220 check
  // map: ~5.7e10 FLOP, over the 5e10 cap; fine as a network.
  json a = json::parse(R"({"format":"stride.arch/1","name":"check",
   "map_pass":{"input":"heights","output":"c2","nodes":[
    {"name":"c1","op":"conv2d","input":"heights","in_channels":1,"out_channels":256,"kernel":3},
    {"name":"c2","op":"conv2d","input":"c1","in_channels":256,"out_channels":1,"kernel":3}]},
   "edge_head":{"outputs":{"time":"o","energy":"o","risk":"o"},"nodes":[
    {"name":"o","op":"linear","input":"feature","in_features":1,"out_features":1}]}})");
  a["map_pass"]["nodes"][1]["in_channels"] = 256;
  a["map_pass"]["nodes"][1]["out_channels"] = 256;
  a["edge_head"]["nodes"][0]["in_features"] = 256;
  SafetensorsFile f = Build(a, 5, 1);
  EXPECT_NO_THROW(CostModel::FromFile(f, "check", NoCheck()));
  auto with_check = [&](int rows, int cols, int edges) {
    SafetensorsFile g = f;
    g.tensors["stride.check.map"] = {"F32", {rows, cols}, std::vector<float>(rows * cols, 0.0f)};
    g.tensors["stride.check.edges"] = {"F32", {edges, 6}, std::vector<float>(edges * 6, 0.0f)};
    g.tensors["stride.check.output"] = {"F32", {edges, 3}, std::vector<float>(edges * 3, 0.0f)};
    return g;
  };
  ExpectError(with_check(220, 220, 4), {"reference check", "'stride.check.map' 220 x 220", "GFLOP"},
              {});
  EXPECT_NO_THROW(CostModel::FromFile(with_check(60, 60, 4), "check", {}));  // zeros in, zeros out
  ExpectError(with_check(4, 40, 4), {"'stride.check.map' (4 x 40) is smaller"}, {});
}

}  // namespace
}  // namespace stride::inference
