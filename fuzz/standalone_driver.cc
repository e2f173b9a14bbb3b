// A main() for the fuzz target where libFuzzer is not available (GCC builds,
// the test suite): builds a small valid weights file, then feeds the target
// seeded random mutations of it (bit flips, byte writes, truncation,
// insertion, header-length edits, digit and token swaps inside the JSON) for
// a given time.
//
//   inference_fuzz [--seconds S] [--seed N] [FILE ...]   (FILEs: extra seeds)
//   inference_fuzz --write-seed PATH                       (the built-in seed, for libFuzzer)

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "stride/inference/cost_model.h"
#include "stride/inference/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

using stride::inference::SafetensorsFile;
using stride::inference::StoredTensor;

// A tiny valid model (conv, batchnorm, pool, head with every head op), its
// reference output computed by the engine itself.
std::vector<std::uint8_t> TinyModel(std::mt19937_64& rng) {
  std::normal_distribution<float> normal(0.0f, 0.5f);
  SafetensorsFile f;
  auto add = [&](const std::string& name, std::vector<std::int64_t> shape, float offset = 0.0f) {
    StoredTensor t{"F32", shape, {}};
    t.values.resize(t.Count());
    for (float& v : t.values) v = normal(rng) + offset;
    f.tensors[name] = t;
  };
  add("c1.weight", {4, 1, 3, 3});
  add("c1.bias", {4});
  add("bn.weight", {4}, 1.0f);
  add("bn.bias", {4});
  add("bn.running_mean", {4});
  add("bn.running_var", {4}, 2.0f);
  for (float& v : f.tensors["bn.running_var"].values) v = std::abs(v);
  add("c2.weight", {8, 4, 2, 2});
  add("m.weight", {4, 10});
  add("t.weight", {3, 12});
  add("t.bias", {3});
  add("o.weight", {1, 3});
  add("o.bias", {1});
  f.metadata["stride.arch"] = R"({"format":"stride.arch/1","name":"tiny",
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
    {"name":"s","op":"sigmoid","input":"o"}]}})";
  f.metadata["stride.input"] =
      R"({"resolution":0.1,"patch_size":8,"feature_stride":2,"heights":"raw"})";
  f.metadata["stride.normalization"] = R"({"time_max":10,"energy_max":100})";
  f.metadata["stride.provenance"] = R"({"source":"fuzz seed"})";
  add("stride.check.map", {9, 10});
  f.tensors["stride.check.edges"] = {
      "F32", {2, 6}, {0.1f, 0.2f, 0.3f, 0.5f, 0.6f, -1.0f, 0.8f, 0.1f, 2.0f, 0.4f, 0.9f, 3.0f}};
  stride::inference::CostModel::Options options;
  options.verify_reference = false;
  const auto model = stride::inference::CostModel::FromFile(f, "seed", options);
  const StoredTensor& map = f.tensors["stride.check.map"];
  const auto features = model.ComputeFeatures({map.values.data(), 9, 10, 0.1, 0.0, 0.0});
  f.tensors["stride.check.output"] = {
      "F32", {2, 3}, model.QueryEdges(features, f.tensors["stride.check.edges"].values, true)};
  return stride::inference::EncodeSafetensors(f);
}

void Mutate(std::vector<std::uint8_t>& b, std::mt19937_64& rng) {
  auto pick = [&](std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(rng() % n); };
  const int edits = 1 + static_cast<int>(rng() % 4);
  for (int k = 0; k < edits; ++k) {
    std::uint64_t header = 0;
    for (int i = 7; i >= 0 && b.size() >= 8; --i) header = (header << 8) | b[i];
    const std::size_t header_end =
        b.size() >= 8 ? static_cast<std::size_t>(std::min<std::uint64_t>(
                            b.size(), 8 + std::min<std::uint64_t>(header, b.size())))
                      : 0;
    switch (rng() % 9) {
      case 0:
        if (!b.empty()) b[pick(b.size())] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
        break;
      case 1:
        if (!b.empty()) b[pick(b.size())] = static_cast<std::uint8_t>(rng());
        break;
      case 2:
        b.resize(pick(b.size() + 1));
        break;
      case 3:
        b.insert(b.begin() + pick(b.size() + 1), static_cast<std::uint8_t>(rng()));
        break;
      case 4:
        if (b.size() >= 8) b[pick(4)] = static_cast<std::uint8_t>(rng());
        break;   // header length
      case 5: {  // a digit inside the JSON header
        if (header_end > 8) {
          const std::size_t i = 8 + pick(header_end - 8);
          if (b[i] >= '0' && b[i] <= '9') b[i] = static_cast<std::uint8_t>('0' + rng() % 10);
        }
        break;
      }
      case 6: {  // a JSON token character
        static const char tokens[] = "{}[]\",:-0123456789eE.tfn ";
        if (header_end > 8)
          b[8 + pick(header_end - 8)] = static_cast<std::uint8_t>(tokens[pick(sizeof tokens - 1)]);
        break;
      }
      case 7: {  // a float in the data section set to something odd
        static const float odd[] = {NAN, INFINITY, -INFINITY, 0.0f, -1.0f, 1e30f, 1e-30f};
        if (b.size() >= header_end + 4 && b.size() > header_end) {
          const std::size_t i = header_end + pick((b.size() - header_end) / 4) * 4;
          if (i + 4 <= b.size()) std::memcpy(&b[i], &odd[pick(7)], 4);
        }
        break;
      }
      default: {  // duplicate a span of the header
        if (header_end > 16) {
          const std::size_t from = 8 + pick(header_end - 8), len = 1 + pick(16);
          if (from + len <= header_end) {
            const std::vector<std::uint8_t> span(b.begin() + from, b.begin() + from + len);
            b.insert(b.begin() + from, span.begin(), span.end());
          }
        }
        break;
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 10.0;
  std::uint64_t seed = 1;
  std::vector<std::vector<std::uint8_t>> corpus;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--seconds" && i + 1 < argc) {
      seconds = std::atof(argv[++i]);
    } else if (a == "--write-seed" && i + 1 < argc) {  // for a libFuzzer corpus
      std::mt19937_64 seed_rng(1);
      const std::vector<std::uint8_t> bytes = TinyModel(seed_rng);
      std::ofstream(argv[++i], std::ios::binary)
          .write(reinterpret_cast<const char*>(bytes.data()),
                 static_cast<std::streamsize>(bytes.size()));
      return 0;
    } else if (a == "--seed" && i + 1 < argc) {
      seed = std::strtoull(argv[++i], nullptr, 10);
    } else {
      std::ifstream in(a, std::ios::binary);
      if (!in) {
        std::fprintf(stderr, "inference_fuzz: cannot read %s\n", a.c_str());
        return 2;
      }
      corpus.emplace_back((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    }
  }
  std::mt19937_64 rng(seed);
  corpus.push_back(TinyModel(rng));
  // The seed itself must load: otherwise every mutation tests only the reader.
  try {
    stride::inference::CostModel::FromFile(
        stride::inference::ParseSafetensors(corpus.back().data(), corpus.back().size(), "seed"),
        "seed", {});
  } catch (const std::exception& e) {
    std::fprintf(stderr, "inference_fuzz: the seed model does not load: %s\n", e.what());
    return 1;
  }
  const auto start = std::chrono::steady_clock::now();
  std::uint64_t runs = 0;
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() <
         seconds) {
    std::vector<std::uint8_t> input = corpus[rng() % corpus.size()];
    Mutate(input, rng);
    LLVMFuzzerTestOneInput(input.data(), input.size());
    ++runs;
  }
  std::printf("inference_fuzz: %llu inputs in %.0f s, no crash (seed %llu)\n",
              static_cast<unsigned long long>(runs), seconds,
              static_cast<unsigned long long>(seed));
  return 0;
}
