// CostModel: loading (and every way a weights file can be bad), parity with
// PyTorch (weights/ and make_case.py run through STRIDE_PYTHON), the feature
// window contract, ISA paths and threads.

#include "stride/inference/cost_model.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>
#include <thread>

#include "executor.h"
#include "graph_compiler.h"
#include "kernels.h"
#include "stride/core/error.h"
#include "stride/terrain/feature_window.h"
#include "stride/terrain/height_map.h"

namespace stride::inference {
namespace {

namespace fs = std::filesystem;

const std::string kSource = STRIDE_SOURCE_DIR;

fs::path DataDir() {
  const fs::path dir = fs::path(STRIDE_BINARY_DIR) / "inference-test-data";
  fs::create_directories(dir);
  return dir;
}

// The newest modification time of the Python that writes test data.
fs::file_time_type PythonTime() {
  fs::file_time_type t = fs::file_time_type::min();
  for (const char* f : {"weights/export.py", "weights/stride_weights/archs.py",
                        "weights/stride_weights/graph_net.py", "weights/stride_weights/model_io.py",
                        "weights/stride_weights/safetensors_io.py", "tests/inference/make_case.py",
                        "tests/inference/make_activations.py", "tests/inference/make_fft_case.py"})
    t = std::max(t, fs::last_write_time(fs::path(kSource) / f));
  return t;
}

// Runs `args` through STRIDE_PYTHON unless `out` is newer than the Python
// sources; writes to a temporary name first (tests run in parallel).
std::string Generate(const std::string& out_name, const std::string& args) {
  const fs::path out = DataDir() / out_name;
  if (fs::exists(out) && fs::last_write_time(out) > PythonTime()) return out.string();
  // One generator at a time (ctest -j runs these tests in parallel processes):
  // the others wait, then find the file.
  const int lock = ::open((DataDir() / "lock").c_str(), O_CREAT | O_RDWR, 0644);
  if (lock >= 0) ::flock(lock, LOCK_EX);
  struct Unlock {
    int fd;
    ~Unlock() {
      if (fd >= 0) ::close(fd);  // releases the lock
    }
  } unlock{lock};
  if (fs::exists(out) && fs::last_write_time(out) > PythonTime()) return out.string();
  const std::string tmp = out.string() + ".tmp" + std::to_string(::getpid());
  const std::string cmd = std::string(STRIDE_PYTHON) + " " + args + " --out " + tmp;
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  fs::rename(tmp, out);
  return out.string();
}

std::string Weights(const std::string& arch, int seed) {
  return Generate(
      arch + "-" + std::to_string(seed) + ".safetensors",
      kSource + "/weights/export.py --arch " + arch + " --random --seed " + std::to_string(seed));
}

SafetensorsFile Case(const std::string& weights, int rows, int cols, int edges, int seed) {
  const std::string name = fs::path(weights).stem().string() + "-case-" + std::to_string(rows) +
                           "x" + std::to_string(cols) + "-" + std::to_string(edges) + "-" +
                           std::to_string(seed) + ".safetensors";
  const std::string args = kSource + "/tests/inference/make_case.py --weights " + weights +
                           " --rows " + std::to_string(rows) + " --cols " + std::to_string(cols) +
                           " --edges " + std::to_string(edges) + " --seed " + std::to_string(seed);
  return ReadSafetensors(Generate(name, args));
}

// max |a - b| / max(|b|, rms(b)): relative error with the tensor's own scale as
// the floor, so near-zero entries do not dominate.
double MaxRelError(const float* a, const float* b, std::size_t n, std::size_t stride = 1,
                   std::size_t offset = 0) {
  double sq = 0.0;
  std::size_t count = 0;
  for (std::size_t i = offset; i < n; i += stride) sq += double(b[i]) * b[i], ++count;
  const double rms = std::sqrt(sq / std::max<std::size_t>(count, 1)) + 1e-12;
  double worst = 0.0;
  for (std::size_t i = offset; i < n; i += stride) {
    const double e = std::abs(double(a[i]) - b[i]) / std::max(std::abs(double(b[i])), rms);
    if (!(e <= worst)) worst = e;
  }
  return worst;
}

MapView ViewOf(const SafetensorsFile& c) {
  const StoredTensor& m = c.tensors.at("map");
  const auto origin = nlohmann::json::parse(c.metadata.at("origin"));
  return {m.values.data(),
          static_cast<int>(m.shape[0]),
          static_cast<int>(m.shape[1]),
          nlohmann::json::parse(c.metadata.at("resolution")).get<double>(),
          origin[0].get<double>(),
          origin[1].get<double>()};
}

struct Parity {
  double features{0.0};
  double time{0.0}, energy{0.0}, risk{0.0};
};

Parity CheckCase(const CostModel& model, const SafetensorsFile& c) {
  const FeatureMap f = model.ComputeFeatures(ViewOf(c));
  const StoredTensor& ref = c.tensors.at("features");
  EXPECT_EQ(f.channels, ref.shape[0]);
  EXPECT_EQ(f.rows, ref.shape[1]);
  EXPECT_EQ(f.cols, ref.shape[2]);
  Parity p;
  if (f.values.size() != ref.values.size()) return {1e9, 1e9, 1e9, 1e9};
  p.features = MaxRelError(f.values.data(), ref.values.data(), ref.values.size());
  const std::vector<float> out = model.QueryEdges(f, c.tensors.at("edges").values, true);
  const std::vector<float>& want = c.tensors.at("expected").values;
  p.time = MaxRelError(out.data(), want.data(), want.size(), 3, 0);
  p.energy = MaxRelError(out.data(), want.data(), want.size(), 3, 1);
  p.risk = MaxRelError(out.data(), want.data(), want.size(), 3, 2);
  // The case must exercise the outputs: most ReLU outputs active.
  for (int k = 0; k < 2; ++k) {
    std::size_t active = 0;
    for (std::size_t i = k; i < want.size(); i += 3) active += want[i] > 0.0f;
    EXPECT_GT(active, want.size() / 3 / 4) << "output " << k << " is mostly zero: a weak case";
  }
  return p;
}

void ExpectParity(const std::string& what, const Parity& p) {
  std::cout << "[parity] " << what << ": features " << p.features << ", time " << p.time
            << ", energy " << p.energy << ", risk " << p.risk << " (max relative error)\n";
  EXPECT_LT(p.features, 1e-4) << what;
  EXPECT_LT(p.time, 1e-4) << what;
  EXPECT_LT(p.energy, 1e-4) << what;
  EXPECT_LT(p.risk, 1e-4) << what;
}

std::vector<std::string> Isas() {
  std::vector<std::string> isas{"generic"};
#if defined(__x86_64__)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) isas.push_back("avx2");
  if (__builtin_cpu_supports("avx512f")) isas.push_back("avx512");
#endif
  return isas;
}

CostModel::Options WithIsa(const std::string& isa, int threads = 1) {
  CostModel::Options o;
  o.isa = isa;
  o.num_threads = threads;
  return o;
}

// ---- Loading ------------------------------------------------------------------

TEST(CostModelTest, LoadsEachArchitectureAndVerifiesItsReference) {
  for (const auto& [arch, params] : {std::pair<std::string, std::int64_t>{"artplanner", 1035779},
                                     {"artplanner_light", 0},
                                     {"stride_small", 0}}) {
    const CostModel m = CostModel::Load(Weights(arch, 1));
    EXPECT_EQ(m.info().arch, arch);
    EXPECT_LE(m.info().check_max_error, 1e-4);
    if (arch == "artplanner") {
      EXPECT_EQ(m.info().patch_size, 50);
      EXPECT_EQ(m.info().feature_stride, 2);
      EXPECT_EQ(m.info().feature_channels, 64);
      EXPECT_EQ(m.info().heights, "raw");
      // Trainable parameters as ArtPlanner counts them, plus BatchNorm statistics.
      const std::int64_t bn_stats = 2 * (32 + 32 + 64 * 4 + 16 + 64 + 3 * 32);
      EXPECT_EQ(m.info().parameters, params + bn_stats);
    }
  }
}

TEST(CostModelTest, EnvironmentForcesTheKernelPath) {
  const std::string w = Weights("stride_small", 1);
  ::setenv("STRIDE_INFERENCE_ISA", "generic", 1);
  EXPECT_EQ(CostModel::Load(w).info().isa, "generic");
  for (const std::string& isa : Isas()) {
    ::setenv("STRIDE_INFERENCE_ISA", isa.c_str(), 1);
    EXPECT_EQ(CostModel::Load(w).info().isa, isa);
  }
  ::setenv("STRIDE_INFERENCE_ISA", "sse9", 1);
  EXPECT_THROW(CostModel::Load(w), InputError);
  ::unsetenv("STRIDE_INFERENCE_ISA");
  EXPECT_EQ(CostModel::Load(w).info().isa, Isas().back());  // the widest by default
}

TEST(CostModelTest, OptionsValidate) {
  EXPECT_NO_THROW(CostModel::Options{}.Validate());
  CostModel::Options o;
  o.num_threads = 0;
  EXPECT_THROW(o.Validate(), InputError);
  o = {};
  o.isa = "sse9";
  EXPECT_THROW(o.Validate(), InputError);
}

// Loads a modified copy of a good file and expects an InputError containing `part`.
void ExpectLoadError(const std::function<void(SafetensorsFile&)>& edit, const std::string& part) {
  SafetensorsFile f = ReadSafetensors(Weights("artplanner_light", 1));
  edit(f);
  try {
    CostModel::FromFile(f, "bad.safetensors", {});
    FAIL() << "loaded; expected an error containing '" << part << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.safetensors"), std::string::npos) << e.what();
  }
}

void EditArch(SafetensorsFile& f, const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json a = nlohmann::json::parse(f.metadata.at("stride.arch"));
  edit(a);
  f.metadata["stride.arch"] = a.dump();
}

TEST(CostModelTest, RejectsBadWeightsFiles) {
  ExpectLoadError([](SafetensorsFile& f) { f.tensors.erase("conv6.weight"); },
                  "missing tensor 'conv6.weight'");
  ExpectLoadError(
      [](SafetensorsFile& f) {
        f.tensors["extra.weight"] = {"F32", {1}, {0.0f}};
      },
      "tensor 'extra.weight' is not used");
  ExpectLoadError(
      [](SafetensorsFile& f) {
        f.tensors["conv2.weight"].shape = {24, 24, 9};
      },
      "must have shape");
  ExpectLoadError([](SafetensorsFile& f) { f.tensors["conv2.weight"].dtype = "I32"; },
                  "has dtype I32, expected a float dtype");
  ExpectLoadError([](SafetensorsFile& f) { f.tensors["conv3.weight"].values[5] += 0.5f; },
                  "reference check failed");
  ExpectLoadError([](SafetensorsFile& f) { f.tensors["bn1.running_var"].values[0] = -1.0f; },
                  "running_var");
  ExpectLoadError([](SafetensorsFile& f) { f.tensors.erase("stride.check.output"); },
                  "stride.check.output");
  ExpectLoadError([](SafetensorsFile& f) { f.metadata.erase("stride.arch"); }, "stride.arch");
  ExpectLoadError([](SafetensorsFile& f) { f.metadata["stride.arch"] = "{not json"; },
                  "not valid JSON");
  ExpectLoadError([](SafetensorsFile& f) { f.metadata.erase("stride.normalization"); },
                  "stride.normalization");
  ExpectLoadError(
      [](SafetensorsFile& f) {
        f.metadata["stride.input"] =
            R"({"resolution":0.04,"patch_size":48,"feature_stride":2,"heights":"raw"})";
      },
      "patch_size 48");
  ExpectLoadError(
      [](SafetensorsFile& f) {
        EditArch(f, [](nlohmann::json& a) { a["map_pass"]["nodes"][0]["op"] = "conv3d"; });
      },
      "unknown layer op 'conv3d'");
  ExpectLoadError(
      [](SafetensorsFile& f) {
        EditArch(f, [](nlohmann::json& a) { a["map_pass"]["nodes"][2]["input"] = "nowhere"; });
      },
      "input 'nowhere'");
  ExpectLoadError(
      [](SafetensorsFile& f) {
        EditArch(f, [](nlohmann::json& a) { a["map_pass"]["nodes"][0]["out_channels"] = 25; });
      },
      "shape");
  ExpectLoadError(
      [](SafetensorsFile& f) {
        EditArch(f, [](nlohmann::json& a) { a["map_pass"]["nodes"][0]["padding"] = "x"; });
      },
      "'padding'");
  ExpectLoadError(
      [](SafetensorsFile& f) {
        EditArch(f, [](nlohmann::json& a) { a["edge_head"]["outputs"].erase("time"); });
      },
      "'time'");
}

TEST(CostModelTest, IgnoresPyTorchBatchNormCounters) {
  // A raw state_dict holds bn.num_batches_tracked (I64); it is not a weight.
  SafetensorsFile f = ReadSafetensors(Weights("artplanner_light", 1));
  f.tensors["bn1.num_batches_tracked"] = {"I64", {}, {1000.0f}};
  EXPECT_NO_THROW(CostModel::FromFile(f, "x", {}));
  f.tensors["conv1.num_batches_tracked"] = {"I64", {}, {1000.0f}};  // conv1 is no BatchNorm
  EXPECT_THROW(CostModel::FromFile(f, "x", {}), InputError);
}

TEST(CostModelTest, RejectsAKernelDeclaredZeroSumThatIsNot) {
  SafetensorsFile f = ReadSafetensors(Weights("stride_small", 1));
  f.tensors["conv1.weight"].values[0] += 0.1f;
  EXPECT_THROW(CostModel::FromFile(f, "x", {}), InputError);
}

TEST(CostModelTest, RejectsBadMaps) {
  const CostModel m = CostModel::Load(Weights("artplanner_light", 1));
  std::vector<float> h(60 * 60, 0.0f);
  EXPECT_THROW(m.ComputeFeatures({h.data(), 40, 60, 0.04, 0, 0}), InputError);  // < receptive field
  EXPECT_THROW(m.ComputeFeatures({h.data(), 60, 60, 0.05, 0, 0}), InputError);  // resolution
  h[77] = std::nanf("");
  EXPECT_THROW(m.ComputeFeatures({h.data(), 60, 60, 0.04, 0, 0}), InputError);  // unknown cell
}

// ---- Parity with PyTorch --------------------------------------------------------

TEST(CostModelParityTest, MatchesPyTorchOnOddMapsForEveryArchitectureAndIsa) {
  for (const std::string arch :
       {"artplanner", "artplanner_light", "stride_small", "stride_small_padded", "stride_net"}) {
    const std::string w = Weights(arch, 1);
    const SafetensorsFile c = Case(w, 61, 77, 300, 5);
    for (const std::string& isa : Isas())
      ExpectParity(arch + " 61x77 " + isa, CheckCase(CostModel::Load(w, WithIsa(isa)), c));
  }
}

TEST(CostModelParityTest, VectorActivationsMatchPyTorchOnEveryIsa) {
  const SafetensorsFile a = ReadSafetensors(
      Generate("activations.safetensors", kSource + "/tests/inference/make_activations.py"));
  const std::vector<float>& x = a.tensors.at("x").values;
  using kernels::Epilogue;
  const std::tuple<const char*, Epilogue, float> cases[] = {
      {"relu", Epilogue::kRelu, 0.0f},       {"leaky_relu_0.1", Epilogue::kLeakyRelu, 0.1f},
      {"elu_1", Epilogue::kElu, 1.0f},       {"elu_0.7", Epilogue::kElu, 0.7f},
      {"sigmoid", Epilogue::kSigmoid, 0.0f}, {"softplus", Epilogue::kSoftplus, 0.0f},
      {"tanh", Epilogue::kTanh, 0.0f}};
  for (const std::string& isa : Isas())
    for (const auto& [name, epilogue, alpha] : cases) {
      const std::vector<float>& want = a.tensors.at(name).values;
      std::vector<float> got(x.size());
      kernels::SelectKernels(isa).activate(epilogue, alpha, x.data(), got.data(),
                                           static_cast<std::int64_t>(x.size()));
      // Relative to max(|y|, 1), as the engine's parity is judged: PyTorch's
      // ELU is exp(x) - 1 in float (0 for |x| < 3e-8), where the engine's
      // expm1 is exact to an ulp; tiny values are checked against float64 in
      // KernelsTest.
      double worst = 0.0;
      for (std::size_t i = 0; i < x.size(); ++i)
        worst = std::max(
            worst, std::abs(double(got[i]) - want[i]) / std::max(std::abs(double(want[i])), 1.0));
      std::cout << "[activation] " << isa << " " << name << " vs PyTorch: max relative error "
                << worst << "\n";
      EXPECT_LT(worst, 1e-6) << isa << " " << name;
    }
}

TEST(CostModelParityTest, MatchesPyTorchOn200x200MapWithTwoThreads) {
  const std::string w = Weights("artplanner", 1);
  const SafetensorsFile c = Case(w, 200, 200, 5000, 7);
  for (const std::string& isa : Isas())
    if (isa != "generic")
      ExpectParity("artplanner 200x200 " + isa + " 2 threads",
                   CheckCase(CostModel::Load(w, WithIsa(isa, 2)), c));
}

TEST(CostModelParityTest, DirectAndFftConvolutionAgree) {
  const std::string w = Weights("artplanner", 1);
  const SafetensorsFile c = Case(w, 61, 77, 300, 5);
  CostModel::Options direct;
  direct.fft_convolution = false;
  ExpectParity("artplanner 61x77 direct 15x15", CheckCase(CostModel::Load(w, direct), c));
  const FeatureMap a = CostModel::Load(w, direct).ComputeFeatures(ViewOf(c));
  const FeatureMap b = CostModel::Load(w).ComputeFeatures(ViewOf(c));
  const double e = MaxRelError(b.values.data(), a.values.data(), a.values.size());
  std::cout << "[fft] artplanner 61x77: FFT vs direct max relative error " << e << "\n";
  EXPECT_LT(e, 1e-4);
}

// One conv step, FFT or direct, on a case of make_fft_case.py: max |error| /
// rms of PyTorch's float64 output.
double ConvErrorVsFloat64(const SafetensorsFile& c, bool fft, const std::string& isa) {
  const StoredTensor& x = c.tensors.at("input");
  const StoredTensor& w = c.tensors.at("weight");
  const StoredTensor& y = c.tensors.at("output");
  Step st;
  st.kind = Kind::kConv, st.name = "conv", st.in = {0}, st.out = 1;
  st.cin = static_cast<int>(w.shape[1]), st.cout = static_cast<int>(w.shape[0]);
  st.blocks = static_cast<int>(RoundUp(st.cout, kernels::kBlock) / kernels::kBlock);
  st.kh = st.kw = static_cast<int>(w.shape[2]);
  st.weights = w.values, st.bias = c.tensors.at("bias").values;
  Pack(st, fft);
  EXPECT_EQ(st.fft, fft);
  Section s;
  s.num_values = 2, s.channels = {st.cin, st.cout};
  s.steps.push_back(std::move(st));
  Workspace::Impl ws;
  ws.images.assign(2, Image{});
  const int h = static_cast<int>(x.shape[1]), wd = static_cast<int>(x.shape[2]);
  ws.images[0] = Allocate(ws, 0, s.channels[0], h, wd, wd, static_cast<std::int64_t>(h) * wd);
  for (int ch = 0; ch < s.channels[0]; ++ch)
    std::copy_n(x.values.data() + static_cast<std::size_t>(ch) * h * wd, h * wd,
                ws.images[0].data + ch * ws.images[0].ps);
  RunSection(s, ws, kernels::SelectKernels(isa), 2, nullptr, 0, -1);
  const Image& out = ws.images[1];
  EXPECT_EQ(out.h, y.shape[1]);
  EXPECT_EQ(out.w, y.shape[2]);
  double sq = 0.0, worst = 0.0;
  for (float v : y.values) sq += double(v) * v;
  const double rms = std::sqrt(sq / y.values.size());
  for (int co = 0; co < out.c; ++co)
    for (int r = 0; r < out.h; ++r)
      for (int q = 0; q < out.w; ++q)
        worst = std::max(
            worst, std::abs(double(out.At(co, r, q)) -
                            y.values[(static_cast<std::size_t>(co) * out.h + r) * out.w + q]));
  return worst / rms;
}

TEST(CostModelParityTest, FftConvolutionMatchesPyTorchInFloat64) {
  // Odd sizes: partial tiles at both edges; kernels 9 (the smallest FFT one),
  // 15 (ArtPlanner's) and 23 (the largest a 32-point tile takes).
  for (const auto& [cin, cout, k, rows, cols] :
       {std::tuple{16, 24, 15, 61, 50}, std::tuple{8, 8, 9, 40, 33},
        std::tuple{4, 12, 23, 47, 70}}) {
    const std::string args = " --cin " + std::to_string(cin) + " --cout " + std::to_string(cout) +
                             " --kernel " + std::to_string(k) + " --rows " + std::to_string(rows) +
                             " --cols " + std::to_string(cols);
    const std::string name = "fft-" + std::to_string(cin) + "-" + std::to_string(cout) + "-" +
                             std::to_string(k) + "-" + std::to_string(rows) + "x" +
                             std::to_string(cols) + ".safetensors";
    const SafetensorsFile c =
        ReadSafetensors(Generate(name, kSource + "/tests/inference/make_fft_case.py" + args));
    for (const std::string& isa : Isas()) {
      const double e_fft = ConvErrorVsFloat64(c, true, isa);
      const double e_direct = ConvErrorVsFloat64(c, false, isa);
      std::cout << "[fft64] " << isa << " " << cin << "->" << cout << " " << k << "x" << k << " on "
                << rows << "x" << cols << ": FFT " << e_fft << ", direct " << e_direct
                << " (max error / rms, vs PyTorch float64)\n";
      EXPECT_LT(e_fft, 2e-5) << isa << " k " << k;
      EXPECT_LT(e_direct, 2e-5) << isa << " k " << k;
    }
  }
}

TEST(CostModelParityTest, PatchFeatureMatchesPyTorchAndTheMapPassWindow) {
  for (const std::string arch : {"artplanner", "stride_small"}) {
    const std::string w = Weights(arch, 1);
    const CostModel m = CostModel::Load(w);
    const SafetensorsFile c = Case(w, 61, 77, 300, 5);
    const FeatureMap f = m.ComputeFeatures(ViewOf(c));
    const StoredTensor& patches = c.tensors.at("patches");
    const StoredTensor& patch_feats = c.tensors.at("patch_features");
    const StoredTensor& edges = c.tensors.at("edges");
    const int p = m.info().patch_size;
    const MapView map = ViewOf(c);
    for (int k = 0; k < patches.shape[0]; ++k) {
      const auto [u, v] = m.FeatureIndex(f, edges.values[6 * k], edges.values[6 * k + 1]);
      EXPECT_EQ(u, static_cast<int>(c.tensors.at("patch_index").values[2 * k]));
      EXPECT_EQ(v, static_cast<int>(c.tensors.at("patch_index").values[2 * k + 1]));
      // The window of (u, v), cut from the map, is the patch PyTorch used.
      std::vector<float> window(p * p);
      for (int i = 0; i < p; ++i)
        for (int j = 0; j < p; ++j)
          window[i * p + j] = map.heights[(f.stride * u + i) * map.cols + f.stride * v + j];
      EXPECT_EQ(
          0, std::memcmp(window.data(), patches.values.data() + k * p * p, sizeof(float) * p * p));
      const std::vector<float> pf = m.PatchFeature(window.data());
      std::vector<float> from_map(f.channels);
      for (int ch = 0; ch < f.channels; ++ch) from_map[ch] = f.At(ch, u, v);
      const double vs_torch =
          MaxRelError(pf.data(), patch_feats.values.data() + k * f.channels, pf.size());
      const double vs_map = MaxRelError(pf.data(), from_map.data(), pf.size());
      std::cout << "[patch] " << arch << " start " << k << ": vs torch " << vs_torch
                << ", vs map pass " << vs_map << "\n";
      EXPECT_LT(vs_torch, 1e-4);
      EXPECT_LT(vs_map, 1e-5);
      if (m.info().heights == "relative") {
        // A patch relative to its start height gives the same feature (zero-sum first kernel).
        const float start = window[(p / 2) * p + p / 2];
        for (float& x : window) x -= start;
        const std::vector<float> rel = m.PatchFeature(window.data());
        EXPECT_LT(MaxRelError(rel.data(), from_map.data(), rel.size()), 1e-4);
      }
    }
  }
}

TEST(CostModelTest, ZeroSumNetworkIgnoresAConstantHeightOffset) {
  const CostModel m = CostModel::Load(Weights("stride_small", 1));
  const SafetensorsFile c = Case(Weights("stride_small", 1), 61, 77, 300, 5);
  MapView view = ViewOf(c);
  const FeatureMap a = m.ComputeFeatures(view);
  std::vector<float> shifted(view.heights, view.heights + view.rows * view.cols);
  for (float& x : shifted) x += 3.25f;
  view.heights = shifted.data();
  const FeatureMap b = m.ComputeFeatures(view);
  EXPECT_LT(MaxRelError(b.values.data(), a.values.data(), a.values.size()), 1e-4);
}

TEST(CostModelTest, ThreadsAndConcurrentQueriesGiveTheSameCosts) {
  const std::string w = Weights("artplanner_light", 1);
  const CostModel one = CostModel::Load(w);
  const CostModel two = one.WithOptions(WithIsa("", 2));
  const SafetensorsFile c = Case(w, 61, 77, 300, 5);
  const FeatureMap f1 = one.ComputeFeatures(ViewOf(c));
  const FeatureMap f2 = two.ComputeFeatures(ViewOf(c));
  EXPECT_EQ(f1.values, f2.values);
  // 3000 edges: several chunks per thread.
  std::vector<float> edges;
  for (int r = 0; r < 10; ++r)
    edges.insert(edges.end(), c.tensors.at("edges").values.begin(),
                 c.tensors.at("edges").values.end());
  const std::vector<float> e1 = one.QueryEdges(f1, edges);
  EXPECT_EQ(e1, two.QueryEdges(f1, edges));
  std::vector<std::vector<float>> results(4);
  std::vector<std::thread> pool;
  for (int t = 0; t < 4; ++t) pool.emplace_back([&, t] { results[t] = two.QueryEdges(f1, edges); });
  for (auto& th : pool) th.join();
  for (const auto& r : results) EXPECT_EQ(r, e1);
  // SI units: time and energy scaled by the file's maxima.
  const std::vector<float> n = one.QueryEdges(f1, edges, true);
  EXPECT_NEAR(e1[0], n[0] * one.info().time_max, 1e-4 * std::abs(e1[0]) + 1e-6);
  EXPECT_NEAR(e1[1], n[1] * one.info().energy_max, 1e-4 * std::abs(e1[1]) + 1e-6);
  EXPECT_EQ(e1[2], n[2]);
}

TEST(CostModelTest, AnEdgeWithANonFiniteValueIsNamed) {
  const std::string w = Weights("artplanner_light", 1);
  const CostModel model = CostModel::Load(w);
  const SafetensorsFile c = Case(w, 61, 77, 300, 5);
  const FeatureMap f = model.ComputeFeatures(ViewOf(c));
  const std::vector<float>& good = c.tensors.at("edges").values;
  EXPECT_EQ(model.QueryEdges(f, good).size(), good.size() / 2);
  const float bad[] = {std::numeric_limits<float>::quiet_NaN(),
                       std::numeric_limits<float>::infinity(),
                       -std::numeric_limits<float>::infinity()};
  for (const float value : bad) {
    std::vector<float> edges = good;
    edges[6 * 123 + 4] = value;
    edges[6 * 200 + 1] = value;  // the first is named
    try {
      model.QueryEdges(f, edges);
      ADD_FAILURE() << "accepted " << value;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("edge 123 has a non-finite value in column 4"),
                std::string::npos)
          << e.what();
    }
  }
}

TEST(CostModelTest, SingleEdgeQueriesGiveTheBatchedCosts) {
  // One edge per call runs the per-pixel kernel path and the thread's own
  // workspace; the costs must be the batched ones, bit for bit.
  for (const std::string arch : {"stride_net", "artplanner_light", "stride_small"}) {
    const std::string w = Weights(arch, 1);
    const SafetensorsFile c = Case(w, 61, 77, 300, 5);
    for (const std::string& isa : Isas()) {
      const CostModel m = CostModel::Load(w, WithIsa(isa));
      const FeatureMap f = m.ComputeFeatures(ViewOf(c));
      const std::vector<float>& edges = c.tensors.at("edges").values;
      const std::vector<float> batched = m.QueryEdges(f, edges);
      const std::int64_t n = static_cast<std::int64_t>(edges.size() / 6);
      for (std::int64_t count : {1, 2, 5, 23}) {
        std::vector<float> one(batched.size());
        for (std::int64_t b = 0; b < n; b += count)
          m.QueryEdges(f, edges.data() + 6 * b, std::min(count, n - b), one.data() + 3 * b);
        EXPECT_EQ(one, batched) << arch << " " << isa << " " << count << " at a time";
      }
    }
  }
}

TEST(CostModelTest, ABatchInAnyOrderGivesEachEdgeItsOwnFeaturesCosts) {
  // A batch runs its edges in the order of their feature rows and finds
  // their features through per-axis tables; each edge must still get the
  // costs of a query of its own (FeatureIndex's feature), wherever its start
  // lies: on cell borders, off the map, or absurdly far.
  const std::string w = Weights("artplanner_light", 1);
  const CostModel m = CostModel::Load(w);
  const SafetensorsFile c = Case(w, 61, 77, 300, 5);
  const FeatureMap f = m.ComputeFeatures(ViewOf(c));
  const double res = f.resolution;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> x(-0.5, 61 * res + 0.5), y(-0.5, 77 * res + 0.5),
      yaw(-3.0, 3.0);
  std::vector<float> edges;
  for (int k = 0; k < 2600; ++k) {
    double sx = f.origin_x + x(rng), sy = f.origin_y + y(rng);
    if (k % 7 == 0)  // a start on the border of two cells
      sx = f.origin_x + (std::floor(x(rng) / res) + 0.5) * res;
    if (k % 11 == 0) sy = k % 2 == 0 ? 1e30 : -3e38;
    if (k % 13 == 0) sx = k % 2 == 0 ? -1e30 : 1e18;
    edges.insert(edges.end(), {static_cast<float>(sx), static_cast<float>(sy),
                               static_cast<float>(yaw(rng)), static_cast<float>(sx + 0.3),
                               static_cast<float>(sy - 0.2), static_cast<float>(yaw(rng))});
  }
  const std::int64_t n = static_cast<std::int64_t>(edges.size() / 6);
  for (int threads : {1, 2}) {
    const CostModel mt = m.WithOptions(WithIsa("", threads));
    const std::vector<float> batched = mt.QueryEdges(f, edges);
    std::vector<float> one(3);
    for (std::int64_t b = 0; b < n; ++b) {
      m.QueryEdges(f, edges.data() + 6 * b, 1, one.data());
      ASSERT_EQ(one, std::vector<float>(batched.begin() + 3 * b, batched.begin() + 3 * b + 3))
          << "edge " << b << " of " << threads << " thread(s), start " << edges[6 * b] << ", "
          << edges[6 * b + 1];
    }
  }
}

TEST(CostModelTest, ABatchWithManyEdgesPerCellSplitsTheTrunkToTheSameBits) {
  // A batch of at least two edges per feature cell computes the trunk
  // layer's feature part once per cell (HeadSplit); its costs must be those
  // of single-edge queries, which never split, bit for bit, on every ISA and
  // thread count, for each shipped head.
  for (const std::string arch : {"stride_net", "artplanner_light", "stride_small"}) {
    const std::string w = Weights(arch, 1);
    const CostModel m0 = CostModel::Load(w);
    const int side = m0.info().patch_size + 5;
    const SafetensorsFile c = Case(w, side, side + 3, 5, 7);
    for (const std::string& isa : Isas())
      for (int threads : {1, 2}) {
        const CostModel m = CostModel::Load(w, WithIsa(isa, threads));
        const FeatureMap f = m.ComputeFeatures(ViewOf(c));
        const int cells = f.rows * f.cols;
        std::mt19937 rng(5);
        std::uniform_real_distribution<double> x(0.0, side * f.resolution),
            y(0.0, (side + 3) * f.resolution), yaw(-3.0, 3.0), step(-0.4, 0.4);
        std::vector<float> edges;
        for (int k = 0; k < 2 * cells + 1100; ++k) {
          const double sx = f.origin_x + x(rng), sy = f.origin_y + y(rng);
          edges.insert(edges.end(),
                       {static_cast<float>(sx), static_cast<float>(sy),
                        static_cast<float>(yaw(rng)), static_cast<float>(sx + step(rng)),
                        static_cast<float>(sy + step(rng)), static_cast<float>(yaw(rng))});
        }
        const std::vector<float> batched = m.QueryEdges(f, edges);
        std::vector<float> one(3);
        for (std::size_t b = 0; b < edges.size() / 6; ++b) {
          m.QueryEdges(f, edges.data() + 6 * b, 1, one.data());
          ASSERT_EQ(one, std::vector<float>(batched.begin() + 3 * b, batched.begin() + 3 * b + 3))
              << arch << " " << isa << " " << threads << " thread(s), " << cells << " cells: edge "
              << b;
        }
      }
  }
}

TEST(CostModelTest, FeatureIndexClampsStartsOffTheMapToItsEdge) {
  // The rule in floating point (floor, ceil, clamp) against the engine's
  // integer form, for starts on and far off the map.
  const CostModel m = CostModel::Load(Weights("stride_small", 1));
  const int rows = 50, cols = 57;
  std::vector<float> h(rows * cols, 0.0f);
  const FeatureMap f = m.ComputeFeatures({h.data(), rows, cols, 0.04, -1.3, 0.7});
  auto axis = [&](double pos, double origin, int size) {
    const double cell = std::floor((pos - origin) / f.resolution + 0.5);
    const double u = std::ceil((cell - f.offset - (f.window - 1) / 2.0) / f.stride - 0.5);
    return static_cast<int>(std::clamp(u, 0.0, static_cast<double>(size - 1)));
  };
  for (double p : {-3e38, -1e30, -0x1p62, -0x1p53, -5.0, -1.3, -1.28, -1.26, 0.0, 0.02, 0.7, 1.1,
                   1.14, 2.5, 9.0, 0x1p53, 1e30, 3e38}) {
    const auto [u, v] = m.FeatureIndex(f, p, p);
    EXPECT_EQ(u, axis(p, f.origin_x, f.rows)) << p;
    EXPECT_EQ(v, axis(p, f.origin_y, f.cols)) << p;
  }
}

// ---- bf16 (Options::precision) ---------------------------------------------------

CostModel::Options WithPrecision(const std::string& precision, const std::string& isa = "") {
  CostModel::Options o = WithIsa(isa);
  o.precision = precision;
  return o;
}

// Whether this CPU runs bf16 dot products (the engine's own cpuid check),
// and the kernels that do.
bool HasBf16() { return kernels::SelectPrecision(kernels::SelectKernels(""), "bf16").bf16; }
const kernels::KernelTable& Bf16Kernels() {
  return *kernels::SelectPrecision(kernels::SelectKernels(""), "bf16").kernels;
}

struct Bf16Error {
  double risk_abs{0.0};
  double time_rel{0.0}, energy_rel{0.0};  ///< |bf16 - fp32| / max(1, |fp32|), normalised outputs
  double time_rms{0.0}, energy_rms{0.0};  ///< the same with the output's RMS as the floor
  double time_scale{0.0}, energy_scale{0.0};  ///< RMS of the fp32 outputs
  double p99{0.0};       ///< 99th percentile of all three errors (floor 1, risk absolute)
  bool identical{true};  ///< every output the same bits as fp32
};

// bf16 against fp32 on one map and its edges, normalised outputs: risk
// absolute; time and energy relative as the load-time reference check and
// `stride bench infer` measure it (floor 1), and with the output's RMS as
// the floor (MaxRelError, stricter where outputs are small).
Bf16Error CompareBf16(const std::string& weights, const MapView& map,
                      const std::vector<float>& edges) {
  const CostModel fp32 = CostModel::Load(weights);
  const CostModel bf16 = fp32.WithOptions(WithPrecision("bf16"));
  const std::vector<float> want = fp32.QueryEdges(fp32.ComputeFeatures(map), edges, true);
  const std::vector<float> got = bf16.QueryEdges(bf16.ComputeFeatures(map), edges, true);
  Bf16Error e;
  e.identical = got == want;
  e.time_rms = MaxRelError(got.data(), want.data(), want.size(), 3, 0);
  e.energy_rms = MaxRelError(got.data(), want.data(), want.size(), 3, 1);
  const std::size_t n = want.size() / 3;
  std::vector<double> all;
  for (std::size_t i = 0; i < want.size(); ++i)
    all.push_back(std::abs(double(got[i]) - want[i]) /
                  (i % 3 == 2 ? 1.0 : std::max(1.0, std::abs(double(want[i])))));
  std::sort(all.begin(), all.end());
  e.p99 = all[static_cast<std::size_t>(0.99 * (all.size() - 1))];
  for (std::size_t b = 0; b < n; ++b) {
    const float* g = &got[3 * b];
    const float* w = &want[3 * b];
    e.time_rel =
        std::max(e.time_rel, std::abs(double(g[0]) - w[0]) / std::max(1.0, std::abs(double(w[0]))));
    e.energy_rel = std::max(e.energy_rel,
                            std::abs(double(g[1]) - w[1]) / std::max(1.0, std::abs(double(w[1]))));
    e.risk_abs = std::max(e.risk_abs, std::abs(double(g[2]) - w[2]));
    e.time_scale += double(w[0]) * w[0] / n, e.energy_scale += double(w[1]) * w[1] / n;
  }
  e.time_scale = std::sqrt(e.time_scale), e.energy_scale = std::sqrt(e.energy_scale);
  return e;
}

// `bound`: on every error (both floors); `p99_bound` on the 99th percentile.
void ExpectBf16Bound(const std::string& what, const Bf16Error& e, double bound, double p99_bound) {
  std::cout << "[bf16] " << what << " vs fp32: risk abs " << e.risk_abs << ", time rel "
            << e.time_rel << ", energy rel " << e.energy_rel << " (floor 1); time " << e.time_rms
            << ", energy " << e.energy_rms << " (floor: RMS " << e.time_scale << ", "
            << e.energy_scale << "); 99th percentile " << e.p99 << "\n";
  for (const double err : {e.risk_abs, e.time_rel, e.energy_rel, e.time_rms, e.energy_rms})
    EXPECT_LE(err, bound) << what;
  EXPECT_LE(e.p99, p99_bound) << what;
  EXPECT_FALSE(e.identical) << what << ": bf16 gave fp32's bits, so it did not run";
}

TEST(CostModelBf16Test, RoundsToNearestEven) {
  EXPECT_EQ(kernels::ToBf16(1.0f), 0x3f80);
  EXPECT_EQ(kernels::ToBf16(1.0f + 0x1p-8f), 0x3f80);             // tie: to the even 1
  EXPECT_EQ(kernels::ToBf16(1.0f + 3 * 0x1p-8f), 0x3f82);         // tie: to the even 1 + 2^-6
  EXPECT_EQ(kernels::ToBf16(1.0f + 0x1p-8f + 0x1p-20f), 0x3f81);  // above the tie: up
  EXPECT_EQ(kernels::ToBf16(-2.5f), 0xc020);
  EXPECT_EQ(kernels::ToBf16(__builtin_inff()), 0x7f80);
  EXPECT_TRUE(std::isnan(kernels::FromBf16(kernels::ToBf16(__builtin_nanf("")))));
  EXPECT_EQ(kernels::FromBf16(kernels::ToBf16(0.15625f)), 0.15625f);  // exact in bf16
  if (!HasBf16()) GTEST_SKIP() << "no AVX512-BF16 on this CPU: the vector conversion is not run";
  // The vector conversion gives the scalar rule's bits, tails included.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-100.0f, 100.0f);
  const kernels::KernelTable& k = Bf16Kernels();
  for (int n : {1, 15, 16, 37}) {
    std::vector<float> lo(n), hi(n);
    for (int i = 0; i < n; ++i) lo[i] = u(rng), hi[i] = u(rng);
    lo[0] = 1.0f + 0x1p-8f, hi[0] = 1.0f + 3 * 0x1p-8f;
    std::vector<std::uint32_t> got(n + 1, 0xdeadbeefu), lo_only(n);
    k.pack_bf16_pairs(lo.data(), hi.data(), n, got.data());
    k.pack_bf16_pairs(lo.data(), nullptr, n, lo_only.data());
    for (int i = 0; i < n; ++i) {
      EXPECT_EQ(got[i], kernels::ToBf16(lo[i]) | std::uint32_t{kernels::ToBf16(hi[i])} << 16) << i;
      EXPECT_EQ(lo_only[i], kernels::ToBf16(lo[i])) << i;
    }
    EXPECT_EQ(got[n], 0xdeadbeefu) << "wrote past " << n;
  }
}

// A 3x3 conv of `cin` to `cout` channels on a 13 x 29 image of random
// values, set up for the bf16 kernel: packed weights, the input as pairs.
struct Bf16ConvCase {
  static constexpr int h = 13, w = 29, oh = h - 2, ow = w - 2;
  static constexpr std::int64_t ps = (h * w + kernels::kSlack + 15) / 16 * 16;
  static constexpr std::int64_t npix = static_cast<std::int64_t>(oh - 1) * w + ow;
  Step st;
  std::vector<float> weights;  ///< [cout][cin][3][3], before packing
  std::vector<float> in;
  std::vector<std::uint32_t> pairs;
  std::vector<std::int64_t> taps;

  Bf16ConvCase(int cin, int cout, std::mt19937& rng) {
    std::normal_distribution<float> g(0.0f, 1.0f);
    st.kind = Kind::kConv, st.cin = cin, st.cout = cout, st.kh = st.kw = 3;
    st.blocks = static_cast<int>(RoundUp(st.cout, kernels::kBlock) / kernels::kBlock);
    st.weights.resize(static_cast<std::size_t>(st.cout) * cin * 9);
    st.bias.resize(st.cout);
    for (float& x : st.weights) x = g(rng);
    for (float& b : st.bias) b = g(rng);
    weights = st.weights;
    Pack(st, false);
    PackBf16(st);
    in.assign(cin * ps + kernels::kSlack, 0.0f);
    for (int c = 0; c < cin; ++c)
      for (int i = 0; i < h * w; ++i) in[c * ps + i] = 3.0f * g(rng);
    pairs.assign((cin + 1) / 2 * ps + kernels::kSlack, 0u);
    for (int c = 0; c < cin; c += 2)
      Bf16Kernels().pack_bf16_pairs(&in[c * ps], c + 1 < cin ? &in[(c + 1) * ps] : nullptr, ps,
                                    &pairs[c / 2 * ps]);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 3; ++x) taps.push_back(y * w + x);
  }
  // The kernel's arguments, writing fp32 to `out` (may be null).
  kernels::ConvArgs Args(float* out, kernels::Epilogue epilogue) const {
    kernels::ConvArgs a;
    a.in_plane = ps, a.in_channels = st.cin, a.taps = taps.data(), a.num_taps = 9;
    a.bias = st.packed_bias.data(), a.blocks = st.blocks, a.channels = st.cout;
    a.out = out, a.out_plane = ps, a.epilogue = epilogue;
    a.in_pairs = pairs.data(), a.weight_pairs = st.packed_bf16.data();
    return a;
  }
};

TEST(CostModelBf16Test, ConvIsFloat64OnTheRoundedOperands) {
  // The bf16 kernel on an odd channel count (a zero partner channel) and an
  // even one, 3x3 taps, a ReLU epilogue: each output is the float64 sum of
  // the bf16-rounded inputs times the bf16-rounded weights, to fp32 accuracy
  // (the products are exact in fp32; only the accumulation rounds).
  if (!HasBf16()) GTEST_SKIP() << "no AVX512-BF16 on this CPU";
  const kernels::KernelTable& k = Bf16Kernels();
  std::mt19937 rng(7);
  for (int cin : {5, 8}) {
    const Bf16ConvCase t(cin, 11, rng);
    using T = Bf16ConvCase;
    std::vector<float> out(RoundUp(t.st.cout, kernels::kBlock) * T::ps + kernels::kSlack, 0.0f);
    k.conv_bf16(t.Args(out.data(), kernels::Epilogue::kRelu), 0, T::npix);
    auto round = [](float x) { return double(kernels::FromBf16(kernels::ToBf16(x))); };
    double worst = 0.0, worst_fp32 = 0.0;
    for (int co = 0; co < t.st.cout; ++co)
      for (int y = 0; y < T::oh; ++y)
        for (int x = 0; x < T::ow; ++x) {
          double sum = t.st.bias[co], exact = t.st.bias[co], scale = 0.0;
          for (int ci = 0; ci < cin; ++ci)
            for (int tap = 0; tap < 9; ++tap) {
              const float v = t.in[ci * T::ps + y * T::w + x + t.taps[tap]];
              const float wt = t.weights[(co * cin + ci) * 9 + tap];
              sum += round(v) * round(wt);
              exact += double(v) * wt;
              scale += std::abs(round(v) * round(wt));
            }
          const double got = out[co * T::ps + y * T::w + x];
          worst = std::max(worst, std::abs(got - std::max(sum, 0.0)) / (scale + 1e-30));
          worst_fp32 = std::max(worst_fp32, std::abs(got - std::max(exact, 0.0)) / (scale + 1e-30));
        }
    std::cout << "[bf16 conv] cin " << cin << ": error vs the rounded operands " << worst
              << ", vs the fp32 operands " << worst_fp32 << " (relative to sum |products|)\n";
    EXPECT_LT(worst, 1e-5) << cin;
    EXPECT_LT(worst_fp32, 1e-2) << cin;
  }
}

TEST(CostModelBf16Test, AConvWritesThePairsOfItsOutputAsPackingThemWould) {
  // ConvArgs::out_pairs: the words pack_bf16_pairs makes of the fp32 output,
  // with or without that output stored, wide or compact (ConvArgs::out_w);
  // an odd last channel pairs with
  // zeros (sigmoid, whose zero is not zero, shows a padded channel leaking
  // in), and nothing is written past the last pair's plane.
  if (!HasBf16()) GTEST_SKIP() << "no AVX512-BF16 on this CPU";
  const kernels::KernelTable& k = Bf16Kernels();
  std::mt19937 rng(9);
  using T = Bf16ConvCase;
  for (int cout : {1, 11, 16}) {
    const Bf16ConvCase t(6, cout, rng);
    const int planes = (cout + 1) / 2;
    constexpr std::uint32_t kUntouched = 0xdeadbeefu;
    std::vector<float> out(RoundUp(cout, kernels::kBlock) * T::ps + kernels::kSlack, 0.0f);
    std::vector<std::uint32_t> both((planes + 1) * T::ps, kUntouched), only = both;
    kernels::ConvArgs a = t.Args(out.data(), kernels::Epilogue::kSigmoid);
    a.out_pairs = both.data();
    k.conv_bf16(a, 0, T::npix);
    a = t.Args(nullptr, kernels::Epilogue::kSigmoid);
    a.out_pairs = only.data();
    k.conv_bf16(a, 0, T::npix);
    // Compact (ConvArgs::out_w): rows of ow words.
    const std::int64_t cps = T::oh * T::ow + kernels::kSlack;
    std::vector<std::uint32_t> compact((planes + 1) * cps, kUntouched);
    a.out_pairs = compact.data(), a.out_plane = cps, a.in_rs = T::w, a.out_w = T::ow;
    k.conv_bf16(a, 0, T::npix);
    std::vector<std::uint32_t> packed(planes * T::ps);
    for (int c = 0; c < cout; c += 2)
      k.pack_bf16_pairs(&out[c * T::ps], c + 1 < cout ? &out[(c + 1) * T::ps] : nullptr, T::npix,
                        &packed[c / 2 * T::ps]);
    for (int c = 0; c < planes; ++c)
      for (std::int64_t p = 0; p < T::npix; ++p) {
        ASSERT_EQ(both[c * T::ps + p], packed[c * T::ps + p])
            << cout << ", pair " << c << ", " << p;
        ASSERT_EQ(only[c * T::ps + p], packed[c * T::ps + p])
            << cout << ", pair " << c << ", " << p;
      }
    for (int c = 0; c < planes; ++c)
      for (int y = 0; y < T::oh; ++y)
        for (int x = 0; x < T::ow; ++x)
          ASSERT_EQ(compact[c * cps + y * T::ow + x], packed[c * T::ps + y * T::w + x])
              << cout << ", compact pair " << c << " at (" << y << ", " << x << ")";
    for (std::int64_t i = planes * cps; i < (planes + 1) * cps; ++i)
      ASSERT_EQ(compact[i], kUntouched) << cout << ": wrote past the last compact pair at " << i;
    for (std::int64_t i = planes * T::ps; i < (planes + 1) * T::ps; ++i) {
      ASSERT_EQ(both[i], kUntouched) << cout << ": wrote past the last pair at " << i;
      ASSERT_EQ(only[i], kUntouched) << cout << ": wrote past the last pair at " << i;
    }
  }
}

TEST(CostModelBf16Test, RandomWeightsStayWithinTheirBoundOfFp32) {
  // Untrained networks amplify rounding more than trained ones: measured up
  // to 3e-2 (ArtPlanner's, 99th percentile 1.4e-2; stride's up to 1.2e-2),
  // so here the bound is 5e-2 and 2e-2 on the 99th percentile; the issue's
  // 1e-2 holds on the trained weights (next test). A wrong pairing or
  // rounding gives errors of order 1.
  if (!HasBf16()) GTEST_SKIP() << "no AVX512-BF16 on this CPU (the fallback has its own test)";
  for (const std::string arch :
       {"stride_net", "stride_small", "stride_small_padded", "artplanner", "artplanner_light"}) {
    const std::string w = Weights(arch, 2);
    const SafetensorsFile c = Case(w, 80, 90, 2000, 11);
    ExpectBf16Bound(arch + " random weights",
                    CompareBf16(w, ViewOf(c), c.tensors.at("edges").values), 5e-2, 2e-2);
    EXPECT_EQ(CostModel::Load(w, WithPrecision("bf16")).info().precision, "bf16") << arch;
  }
}

TEST(CostModelBf16Test, TrainedWeightsStayWithinTheBoundOfFp32) {
  if (!HasBf16()) GTEST_SKIP() << "no AVX512-BF16 on this CPU (the fallback has its own test)";
  for (const char* name : {"motion_cost", "artplanner"}) {
    const std::string w = kSource + "/weights/" + name + ".safetensors";
    // make_case.py's map: smooth terrain with steps, random origin, 200 x 200
    // (the planner's 8 m map at 4 cm).
    const SafetensorsFile c = Case(w, 200, 200, 5000, 13);
    ExpectBf16Bound(std::string(name) + " trained weights",
                    CompareBf16(w, ViewOf(c), c.tensors.at("edges").values), 1e-2, 1e-2);
  }
}

TEST(CostModelBf16Test, FallsBackToFp32WhereTheKernelsLackBf16) {
  // Forced kernels without bf16 dot products (as on an AVX2 robot or ARM):
  // "bf16" runs fp32, says so, and gives fp32's bits.
  const std::string w = Weights("stride_small", 1);
  const SafetensorsFile c = Case(w, 61, 77, 300, 5);
  for (const std::string& isa : Isas()) {
    if (isa == "avx512" && HasBf16()) continue;
    const CostModel fp32 = CostModel::Load(w, WithIsa(isa));
    const CostModel asked = CostModel::Load(w, WithPrecision("bf16", isa));
    EXPECT_EQ(asked.info().precision, "fp32") << isa;
    EXPECT_NE(asked.info().precision_note.find("fp32 used"), std::string::npos)
        << isa << ": " << asked.info().precision_note;
    const FeatureMap f = asked.ComputeFeatures(ViewOf(c));
    EXPECT_EQ(f.values, fp32.ComputeFeatures(ViewOf(c)).values) << isa;
    EXPECT_EQ(asked.QueryEdges(f, c.tensors.at("edges").values),
              fp32.QueryEdges(f, c.tensors.at("edges").values))
        << isa;
  }
  // fp32 is the default and reports itself.
  EXPECT_EQ(CostModel::Load(w).info().precision, "fp32");
  EXPECT_EQ(CostModel::Load(w).info().precision_note, "");
}

TEST(CostModelBf16Test, ThreadsGiveTheSameBits) {
  // The direct convs, the fused pool and the FFT products in bf16, on 1 and
  // 3 threads (bf16 or its fp32 fallback, whichever this CPU runs).
  for (const std::string arch : {"artplanner", "stride_net"}) {
    const std::string w = Weights(arch, 1);
    const SafetensorsFile c = Case(w, 61, 77, 300, 5);
    CostModel::Options three = WithPrecision("bf16");
    three.num_threads = 3;
    const CostModel one = CostModel::Load(w, WithPrecision("bf16"));
    EXPECT_EQ(one.ComputeFeatures(ViewOf(c)).values,
              one.WithOptions(three).ComputeFeatures(ViewOf(c)).values)
        << arch;
  }
}

TEST(CostModelBf16Test, AWorkspaceCarriesNothingFromOneMapToTheNext) {
  // A conv hands the next one its output as bf16 pairs, written range by
  // range as it computes them: a range left out would keep the pairs of
  // the map before. One workspace on map A, then B, then A again, on 1 and
  // 3 threads, gives a fresh workspace's bits.
  for (const std::string arch : {"stride_net", "stride_small"}) {
    const std::string w = Weights(arch, 1);
    const SafetensorsFile a = Case(w, 61, 77, 300, 5), b = Case(w, 61, 77, 300, 6);
    for (int threads : {1, 3}) {
      CostModel::Options o = WithPrecision("bf16");
      o.num_threads = threads;
      const CostModel model = CostModel::Load(w, o);
      const std::vector<float> fresh = model.ComputeFeatures(ViewOf(a)).values;
      Workspace ws;
      const std::vector<float> first = model.ComputeFeatures(ViewOf(a), &ws).values;
      const std::vector<float> other = model.ComputeFeatures(ViewOf(b), &ws).values;
      EXPECT_NE(other, first) << arch;
      EXPECT_EQ(model.ComputeFeatures(ViewOf(a), &ws).values, fresh) << arch << ", " << threads;
      EXPECT_EQ(first, fresh) << arch;
    }
  }
}

TEST(CostModelBf16Test, Bf16LeavesFp32Unchanged) {
  // A bf16 model made first (its weights converted) must not change the fp32
  // model sharing them: same bits as a model that never saw bf16.
  const std::string w = Weights("artplanner", 1);
  const SafetensorsFile c = Case(w, 61, 77, 300, 5);
  const CostModel bf16 = CostModel::Load(w, WithPrecision("bf16"));
  const CostModel fp32 = bf16.WithOptions(WithIsa(""));
  const FeatureMap f = fp32.ComputeFeatures(ViewOf(c));
  EXPECT_EQ(f.values, CostModel::Load(w).ComputeFeatures(ViewOf(c)).values);
  ExpectParity("artplanner fp32 after bf16", CheckCase(fp32, c));
  CostModel::Options bad;
  bad.precision = "fp16";
  EXPECT_THROW(bad.Validate(), InputError);
}

TEST(CostModelTest, FeatureIndexIsTerrainsFeatureWindow) {
  // datagen stores terrain::FeatureWindowAt's window as a sample's patch; the
  // engine must read the feature of that same window.
  const CostModel m = CostModel::Load(Weights("artplanner_light", 1));
  terrain::HeightMap map(97, 130, 0.04, {-1.3, 0.7});
  std::vector<float> h(97 * 130, 0.0f);
  const FeatureMap f = m.ComputeFeatures({h.data(), 97, 130, 0.04, -1.3, 0.7});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> x(-1.3, -1.3 + 97 * 0.04), y(0.7, 0.7 + 130 * 0.04);
  int inside = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector2d p(x(rng), y(rng));
    const terrain::FeatureWindow w =
        terrain::FeatureWindowAt(map, p, m.info().patch_size, m.info().feature_stride);
    const auto [u, v] = m.FeatureIndex(f, p.x(), p.y());
    if (!w.inside) continue;  // the engine clamps those to the nearest computed feature
    ++inside;
    EXPECT_EQ(u, w.feature.i) << p.transpose();
    EXPECT_EQ(v, w.feature.j) << p.transpose();
  }
  EXPECT_GT(inside, 500);
}

TEST(MotionFeaturesTest, FollowArtPlanner) {
  const float edge[6] = {1.0f, 2.0f, 3.0f, 4.0f, 6.0f, -3.0f};
  double f[10];
  MotionFeatures(edge, f);
  EXPECT_DOUBLE_EQ(f[0], 3.0);
  EXPECT_DOUBLE_EQ(f[1], 4.0);
  EXPECT_DOUBLE_EQ(f[2], 5.0);
  EXPECT_DOUBLE_EQ(f[3], std::atan2(4.0, 3.0));
  EXPECT_NEAR(f[4], -6.0 + 2 * M_PI, 1e-12);  // wrapped to (-pi, pi]
  EXPECT_NEAR(f[5], std::cos(-6.0), 1e-12);
  EXPECT_DOUBLE_EQ(f[7], 3.0);
  EXPECT_DOUBLE_EQ(WrapAngle(-M_PI), M_PI);
  EXPECT_DOUBLE_EQ(WrapAngle(M_PI), M_PI);
}

}  // namespace
}  // namespace stride::inference
