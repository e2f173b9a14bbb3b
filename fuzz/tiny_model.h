#pragma once

// Small valid weights files, their reference outputs computed by the engine
// itself: the built-in seeds of the safetensors fuzz target, written to
// fuzz/corpus/safetensors by fuzz/make_corpus.sh. Together they use every
// layer op of `stride.arch` (conv2d with bias, padding, stride, dilation and
// zero_sum; batchnorm; relu, leaky_relu, elu, sigmoid, softplus, tanh; max
// and average pools; linear, concat, dropout, motion_features), both risk
// outputs (success, risk), both height conventions, and a 9 x 9 convolution,
// which the engine runs as an FFT convolution.

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "stride/inference/cost_model.h"
#include "stride/inference/safetensors.h"

struct SeedTensor {
  std::string name;
  std::vector<std::int64_t> shape;
  bool zero_sum{false};  ///< conv weights whose every (out, in) kernel sums to zero
};

struct SeedModel {
  std::string arch;   ///< stride.arch
  std::string input;  ///< stride.input
  std::vector<SeedTensor> tensors;
  int check_rows{0}, check_cols{0};  ///< the reference map
};

inline std::vector<std::uint8_t> BuildSeedModel(const SeedModel& spec, std::uint64_t seed) {
  using stride::inference::SafetensorsFile;
  using stride::inference::StoredTensor;
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> normal(0.0f, 0.5f);
  SafetensorsFile f;
  for (const SeedTensor& s : spec.tensors) {
    StoredTensor t{"F32", s.shape, {}};
    t.values.resize(t.Count());
    for (float& v : t.values) v = normal(rng);
    const auto ends_with = [&](const std::string& tail) {
      return s.name.size() >= tail.size() &&
             s.name.compare(s.name.size() - tail.size(), tail.size(), tail) == 0;
    };
    if (ends_with("running_var"))
      for (float& v : t.values) v = std::abs(v) + 0.5f;
    if (s.zero_sum) {
      const std::int64_t taps = s.shape[2] * s.shape[3];
      for (std::int64_t k = 0; k < s.shape[0] * s.shape[1]; ++k) {
        double sum = 0;
        for (std::int64_t i = 0; i < taps; ++i) sum += t.values[k * taps + i];
        for (std::int64_t i = 0; i < taps; ++i)
          t.values[k * taps + i] -= static_cast<float>(sum / taps);
      }
    }
    f.tensors[s.name] = t;
  }
  f.metadata["stride.arch"] = spec.arch;
  f.metadata["stride.input"] = spec.input;
  f.metadata["stride.normalization"] = R"({"time_max":10,"energy_max":100})";
  f.metadata["stride.provenance"] = R"({"source":"fuzz seed"})";
  StoredTensor map{"F32", {spec.check_rows, spec.check_cols}, {}};
  map.values.resize(map.Count());
  for (float& v : map.values) v = normal(rng);
  f.tensors["stride.check.map"] = map;
  f.tensors["stride.check.edges"] = {
      "F32", {2, 6}, {0.1f, 0.2f, 0.3f, 0.5f, 0.6f, -1.0f, 0.8f, 0.1f, 2.0f, 0.4f, 0.9f, 3.0f}};
  stride::inference::CostModel::Options options;
  options.verify_reference = false;
  const auto model = stride::inference::CostModel::FromFile(f, "seed", options);
  const auto features = model.ComputeFeatures(
      {map.values.data(), spec.check_rows, spec.check_cols, model.info().resolution, 0.0, 0.0});
  f.tensors["stride.check.output"] = {
      "F32", {2, 3}, model.QueryEdges(features, f.tensors["stride.check.edges"].values, true)};
  return stride::inference::EncodeSafetensors(f);
}

inline std::vector<SeedModel> SeedModels() {
  std::vector<SeedModel> m;
  // Padded 3 x 3 conv, batchnorm, leaky ReLU, max pool, dilated conv; a head
  // with every head op but the activations of the next two.
  m.push_back({R"({"format":"stride.arch/1","name":"tiny",
   "map_pass":{"input":"heights","output":"c2","nodes":[
    {"name":"c1","op":"conv2d","input":"heights","in_channels":1,"out_channels":4,"kernel":3,"padding":1,"bias":true},
    {"name":"bn","op":"batchnorm","input":"c1","channels":4},
    {"name":"a","op":"leaky_relu","input":"bn","negative_slope":0.3},
    {"name":"p","op":"maxpool2d","input":"a","kernel":2},
    {"name":"c2","op":"conv2d","input":"p","in_channels":4,"out_channels":8,"kernel":2,"dilation":2}]},
   "edge_head":{"outputs":{"time":"o","energy":"o","success":"s"},"nodes":[
    {"name":"mf","op":"motion_features","input":"edges"},
    {"name":"m","op":"linear","input":"mf","in_features":10,"out_features":4},
    {"name":"j","op":"concat","inputs":["feature","m"]},
    {"name":"d","op":"dropout","input":"j"},
    {"name":"t","op":"linear","input":"d","in_features":12,"out_features":3,"bias":true},
    {"name":"e","op":"elu","input":"t"},
    {"name":"o","op":"linear","input":"e","in_features":3,"out_features":1,"bias":true},
    {"name":"s","op":"sigmoid","input":"o"}]}})",
               R"({"resolution":0.1,"patch_size":8,"feature_stride":2,"heights":"raw"})",
               {{"c1.weight", {4, 1, 3, 3}},
                {"c1.bias", {4}},
                {"bn.weight", {4}},
                {"bn.bias", {4}},
                {"bn.running_mean", {4}},
                {"bn.running_var", {4}},
                {"c2.weight", {8, 4, 2, 2}},
                {"m.weight", {4, 10}},
                {"t.weight", {3, 12}},
                {"t.bias", {3}},
                {"o.weight", {1, 3}},
                {"o.bias", {1}}},
               9,
               10});
  // A zero-sum first conv, a 9 x 9 conv of 4 channels (the FFT path), ReLU,
  // average pool, strided conv, softplus; a head with tanh and a risk output.
  m.push_back({R"({"format":"stride.arch/1","name":"fft",
   "map_pass":{"input":"heights","output":"sp","nodes":[
    {"name":"c1","op":"conv2d","input":"heights","in_channels":1,"out_channels":4,"kernel":3,"zero_sum":true},
    {"name":"r1","op":"relu","input":"c1"},
    {"name":"c9","op":"conv2d","input":"r1","in_channels":4,"out_channels":4,"kernel":9,"bias":true},
    {"name":"r","op":"relu","input":"c9"},
    {"name":"p","op":"avgpool2d","input":"r","kernel":2,"stride":2},
    {"name":"c2","op":"conv2d","input":"p","in_channels":4,"out_channels":6,"kernel":3,"stride":2},
    {"name":"sp","op":"softplus","input":"c2"}]},
   "edge_head":{"outputs":{"time":"o","energy":"o","risk":"s"},"nodes":[
    {"name":"mf","op":"motion_features","input":"edges"},
    {"name":"j","op":"concat","inputs":["feature","mf"]},
    {"name":"l","op":"linear","input":"j","in_features":16,"out_features":5,"bias":true},
    {"name":"th","op":"tanh","input":"l"},
    {"name":"o","op":"linear","input":"th","in_features":5,"out_features":1,"bias":true},
    {"name":"s","op":"sigmoid","input":"o"}]}})",
               R"({"resolution":0.04,"patch_size":16,"feature_stride":4,"heights":"relative"})",
               {{"c1.weight", {4, 1, 3, 3}, true},
                {"c9.weight", {4, 4, 9, 9}},
                {"c9.bias", {4}},
                {"c2.weight", {6, 4, 3, 3}},
                {"l.weight", {5, 16}},
                {"l.bias", {5}},
                {"o.weight", {1, 5}},
                {"o.bias", {1}}},
               40,
               43});
  // ELU with its alpha, a stride-1 max pool, batchnorm as the last map op; a
  // head with ReLU, leaky ReLU and a dropout with its p.
  m.push_back({R"({"format":"stride.arch/1","name":"acts",
   "map_pass":{"input":"heights","output":"bn","nodes":[
    {"name":"c1","op":"conv2d","input":"heights","in_channels":1,"out_channels":3,"kernel":2,"bias":true},
    {"name":"e","op":"elu","input":"c1","alpha":0.5},
    {"name":"mp","op":"maxpool2d","input":"e","kernel":3,"stride":1},
    {"name":"c2","op":"conv2d","input":"mp","in_channels":3,"out_channels":4,"kernel":1},
    {"name":"bn","op":"batchnorm","input":"c2","channels":4,"eps":0.001}]},
   "edge_head":{"outputs":{"time":"t","energy":"t","success":"s"},"nodes":[
    {"name":"mf","op":"motion_features","input":"edges"},
    {"name":"l","op":"linear","input":"mf","in_features":10,"out_features":6,"bias":true},
    {"name":"r","op":"relu","input":"l"},
    {"name":"d","op":"dropout","input":"r","p":0.1},
    {"name":"j","op":"concat","inputs":["d","feature"]},
    {"name":"lr","op":"leaky_relu","input":"j","negative_slope":0.01},
    {"name":"t","op":"linear","input":"lr","in_features":10,"out_features":1},
    {"name":"s","op":"sigmoid","input":"t"}]}})",
               R"({"resolution":0.05,"patch_size":4,"feature_stride":1,"heights":"raw"})",
               {{"c1.weight", {3, 1, 2, 2}},
                {"c1.bias", {3}},
                {"c2.weight", {4, 3, 1, 1}},
                {"bn.weight", {4}},
                {"bn.bias", {4}},
                {"bn.running_mean", {4}},
                {"bn.running_var", {4}},
                {"l.weight", {6, 10}},
                {"l.bias", {6}},
                {"t.weight", {1, 10}}},
               12,
               11});
  return m;
}
