// The `stride` Python module: the calls the `stride` program makes, with
// NumPy arrays in and out (README, "Python").
//
// Bad input raises stride.InputError, a ValueError whose message is the one
// the program prints before exiting with code 2: both come from the same
// library calls. Where the program names a file, the module names the
// argument instead ("map: 'resolution' must be ...").
//
// Copies: CostModel.query reads a C-contiguous float32 elevation and edge
// array in place and writes into the array it returns; terrain() returns
// arrays over the generated map's own memory. Other dtypes or layouts are
// converted once. The GIL is released while the engine, the planner or the
// simulation runs.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "stride/core/error.h"
#include "stride/core/random.h"
#include "stride/core/robot.h"
#include "stride/core/version.h"
#include "stride/datagen/rollout.h"
#include "stride/datagen/rollout_report.h"
#include "stride/inference/cost_model.h"
#include "stride/navigation/navigate.h"
#include "stride/planner/plan_query.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/npz.h"
#include "stride/terrain/terrain_generator.h"

namespace py = pybind11;
using namespace pybind11::literals;

namespace stride::python {
namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::vector<std::size_t> ShapeOf(const py::array& a) {
  return std::vector<std::size_t>(a.shape(), a.shape() + a.ndim());
}

// JSON (the program's --json / path.json content) as Python objects.
py::object ToPython(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

// A pose (x, y, yaw) from any sequence of three numbers.
std::array<double, 3> ToPose(const py::handle& value, const char* what) {
  const auto fail = [&]() {
    STRIDE_THROW_INPUT(what << ": expected x, y, yaw (three numbers), got "
                            << py::repr(value).cast<std::string>());
  };
  if (!py::isinstance<py::sequence>(value) || py::isinstance<py::str>(value)) fail();
  const py::sequence seq = py::reinterpret_borrow<py::sequence>(value);
  if (seq.size() != 3) fail();
  std::array<double, 3> pose{};
  for (std::size_t k = 0; k < 3; ++k) {
    try {
      pose[k] = py::float_(seq[k]).cast<double>();
    } catch (const py::error_already_set&) {
      fail();
    }
  }
  return pose;
}

std::array<double, 2> ToOrigin(const py::handle& value) {
  const DoubleArray a = DoubleArray::ensure(value);
  if (!a || a.size() != 2 || a.ndim() != 1)
    STRIDE_THROW_INPUT("origin: must be an array of 2 numbers (x, y of cell (0, 0), m), got "
                       << py::repr(value).cast<std::string>());
  return {a.at(0), a.at(1)};
}

// A map as a map file holds it: a path to an .npz, or a mapping with
// "elevation", "resolution", "origin" and extra layers (what terrain() returns).
terrain::HeightMap ToHeightMap(const py::handle& map) {
  if (py::isinstance<py::str>(map) || py::hasattr(map, "__fspath__"))
    return terrain::LoadHeightMap(py::str(py::module_::import("os").attr("fspath")(map)));
  if (!py::isinstance<py::dict>(map))
    STRIDE_THROW_INPUT("map: expected a path to an .npz map file or a dict of its arrays, got "
                       << py::str(py::type::of(map)).cast<std::string>());
  terrain::NpzArrays arrays;
  for (const auto& [key, value] : py::reinterpret_borrow<py::dict>(map)) {
    const std::string name = py::str(key);
    if (name == "resolution" || name == "origin") {
      const DoubleArray a = DoubleArray::ensure(value);
      if (!a) STRIDE_THROW_INPUT("map: '" << name << "' must be numeric");
      arrays[name] = terrain::NpyArray::From(terrain::DType::kFloat64, ShapeOf(a), a.data());
    } else {
      const py::array raw = py::array::ensure(value);
      // Only numeric arrays are layers (terrain() adds its type name and difficulty).
      if (!raw || !(raw.dtype().kind() == 'f' || raw.dtype().kind() == 'i' ||
                    raw.dtype().kind() == 'u' || raw.dtype().kind() == 'b') ||
          raw.ndim() == 0) {
        if (name == terrain::HeightMap::kElevation)
          STRIDE_THROW_INPUT("map: 'elevation' must be a numeric 2-D array");
        continue;
      }
      const FloatArray a = FloatArray::ensure(raw);
      arrays[name] = terrain::NpyArray::From(terrain::DType::kFloat32, ShapeOf(a), a.data());
    }
  }
  return terrain::HeightMapFromArrays(arrays, "map");
}

// An array over one layer of a map that `owner` keeps alive.
py::array LayerArray(const terrain::HeightMap::Layer& layer, const py::object& owner) {
  return py::array_t<float>({static_cast<py::ssize_t>(layer.rows()), static_cast<py::ssize_t>(layer.cols())},
                            layer.data(), owner);
}

py::dict Terrain(const std::optional<std::string>& type, std::optional<double> difficulty,
                 std::uint64_t seed, const std::optional<std::string>& config) {
  const terrain::TerrainOptions options =
      config ? terrain::TerrainOptions::LoadFile(*config) : terrain::TerrainOptions{};
  const terrain::TerrainChoice choice = terrain::ChooseTerrain(
      type.value_or(""), difficulty.value_or(std::numeric_limits<double>::quiet_NaN()), seed);
  std::unique_ptr<terrain::HeightMap> map;
  {
    py::gil_scoped_release release;
    map = std::make_unique<terrain::HeightMap>(
        terrain::GenerateTerrain(options, choice.type, choice.difficulty, seed));
  }
  const terrain::HeightMap* m = map.get();
  const py::capsule owner(map.release(),
                          [](void* p) { delete static_cast<terrain::HeightMap*>(p); });
  py::dict out;
  out["elevation"] = LayerArray(m->elevation(), owner);
  for (const std::string& name : m->LayerNames()) out[py::str(name)] = LayerArray(m->layer(name), owner);
  out["resolution"] = m->resolution();
  out["origin"] = py::array_t<double>(2, m->origin().data());
  out["type"] = terrain::TerrainTypeName(choice.type);
  out["difficulty"] = choice.difficulty;
  out["seed"] = seed;
  return out;
}

py::array_t<float> Query(const inference::CostModel& model, const py::handle& elevation,
                         double resolution, const py::handle& origin, const py::handle& edges,
                         bool normalized) {
  const FloatArray heights = FloatArray::ensure(elevation);
  if (!heights || heights.ndim() != 2)
    STRIDE_THROW_INPUT("elevation: must be a 2-D array of heights [rows, cols], got "
                       << (heights ? std::to_string(heights.ndim()) + "-D" : std::string("no array")));
  const std::array<double, 2> o = ToOrigin(origin);
  const FloatArray e = FloatArray::ensure(edges);
  if (!e) STRIDE_THROW_INPUT("edges: must be a numeric array [B, 6]");
  inference::CheckEdgeShape(ShapeOf(e), "edges");
  const inference::MapView view{heights.data(), static_cast<int>(heights.shape(0)),
                                static_cast<int>(heights.shape(1)), resolution, o[0], o[1]};
  const py::ssize_t count = e.shape(0);
  py::array_t<float> out({count, py::ssize_t{3}});
  float* costs = out.mutable_data();
  const float* edge_data = e.data();
  {
    py::gil_scoped_release release;
    const inference::FeatureMap features = model.ComputeMapFeatures(view);
    try {
      model.QueryEdges(features, edge_data, count, costs, normalized);
    } catch (const InputError& error) {
      STRIDE_THROW_INPUT("edges: " << error.what());
    }
  }
  return out;
}

py::dict Info(const inference::CostModel& model) {
  const inference::ModelInfo& i = model.info();
  return py::dict("arch"_a = i.arch, "resolution"_a = i.resolution, "patch_size"_a = i.patch_size,
                  "feature_stride"_a = i.feature_stride, "heights"_a = i.heights,
                  "reference"_a = i.reference, "time_max"_a = i.time_max,
                  "energy_max"_a = i.energy_max, "feature_channels"_a = i.feature_channels,
                  "parameters"_a = i.parameters, "isa"_a = i.isa, "precision"_a = i.precision,
                  "precision_note"_a = i.precision_note);
}

py::object Plan(const std::string& weights, const py::handle& map, const py::handle& start,
                const py::handle& goal, const std::string& robot, const std::optional<std::string>& config,
                std::optional<std::int64_t> seed, int threads, bool shortest,
                const py::handle& exploration_path, const std::string& precision) {
  const terrain::HeightMap height_map = ToHeightMap(map);
  planner::PlanQuery query;
  query.weights = weights;
  query.shortest = shortest;
  query.threads = threads;
  query.precision = precision;
  query.robot = robot;
  query.config = config.value_or("");
  query.seed = seed.value_or(-1);
  const auto s = ToPose(start, "start");
  query.start = {s[0], s[1], s[2]};
  const bool exploration = !exploration_path.is_none();
  if (exploration) {
    if (!goal.is_none()) STRIDE_THROW_INPUT("goal: give a goal or an exploration_path, not both");
    if (!py::isinstance<py::sequence>(exploration_path) || py::len(exploration_path) == 0)
      STRIDE_THROW_INPUT("exploration_path: expected a list of [x, y, yaw] poses");
    for (const py::handle& p : exploration_path) {
      const auto g = ToPose(p, "exploration_path");
      query.goals.push_back({g[0], g[1], g[2]});
    }
  } else {
    if (goal.is_none()) STRIDE_THROW_INPUT("goal: required (or exploration_path)");
    const auto g = ToPose(goal, "goal");
    query.goals.push_back({g[0], g[1], g[2]});
  }
  planner::PlanAnswer answer;
  {
    py::gil_scoped_release release;
    answer = planner::RunPlanQuery(height_map, query);
  }
  return ToPython(planner::PlanJson(answer, exploration));
}

py::object Rollout(const std::string& robot_file, const py::handle& map, const py::handle& start,
                   const py::handle& goal, int trials, std::int64_t seed,
                   const std::optional<std::string>& config, bool pushes) {
  if (seed < 0) STRIDE_THROW_INPUT("seed: expected a number >= 0, got " << seed);
  const RobotDescription robot = LoadRobot(robot_file);
  const terrain::HeightMap height_map = ToHeightMap(map);
  datagen::RolloutOptions options =
      config ? datagen::RolloutOptions::LoadFile(*config) : datagen::RolloutOptions{};
  if (!pushes) options.pushes.enabled = false;
  const auto s = ToPose(start, "start");
  const auto g = ToPose(goal, "goal");
  const datagen::Pose2 start_pose{s[0], s[1], s[2]}, goal_pose{g[0], g[1], g[2]};
  nlohmann::json report;
  {
    py::gil_scoped_release release;
    datagen::RolloutRunner runner(height_map, robot, options);
    const datagen::RolloutResult r =
        runner.Run(start_pose, goal_pose, trials, RandomStream(static_cast<std::uint64_t>(seed)));
    report = datagen::RolloutReport(r, runner.TimeLimit(start_pose, goal_pose));
  }
  return ToPython(report);
}

py::object Navigate(const std::string& weights, const py::handle& map, const py::handle& start,
                    const py::handle& goal, const std::string& robot, const std::string& planner,
                    int runs, std::int64_t seed, const std::optional<std::string>& config,
                    const std::optional<std::string>& rollout_config, double lookahead,
                    double curvature_gain, double search_ahead, int threads) {
  if (seed < 0) STRIDE_THROW_INPUT("seed: expected a number >= 0, got " << seed);
  const terrain::HeightMap height_map = ToHeightMap(map);
  navigation::NavigateQuery query;
  query.plan.weights = weights;
  query.plan.planner = planner;
  query.plan.threads = threads;
  query.plan.robot = robot;
  query.plan.config = config.value_or("");
  query.plan.seed = seed;
  const auto s = ToPose(start, "start");
  const auto g = ToPose(goal, "goal");
  query.plan.start = {s[0], s[1], s[2]};
  query.plan.goals = {{g[0], g[1], g[2]}};
  query.rollout_config = rollout_config.value_or("");
  query.follower.lookahead = lookahead;
  query.follower.curvature_gain = curvature_gain;
  query.follower.search_ahead = search_ahead;
  query.runs = runs;
  query.seed = static_cast<std::uint64_t>(seed);
  nlohmann::json report;
  {
    py::gil_scoped_release release;
    report = navigation::NavigateJson(navigation::Navigate(height_map, query), planner);
  }
  return ToPython(report);
}

}  // namespace
}  // namespace stride::python

PYBIND11_MODULE(stride, m) {
  using namespace stride::python;
  m.doc() =
      "stride: learned motion costs for legged-robot navigation (terrains, rollouts, the cost "
      "network engine and the planner).";
  m.attr("__version__") = stride::kVersion;
  // ValueError and RuntimeError subclasses: `except ValueError` catches bad input.
  py::register_exception<stride::InputError>(m, "InputError", PyExc_ValueError);
  py::register_exception<stride::InternalError>(m, "InternalError", PyExc_RuntimeError);

  py::class_<stride::inference::CostModel>(m, "CostModel",
                                           "A cost network loaded from a weights file (.safetensors).")
      .def(py::init([](const std::string& path, int threads, const std::string& precision) {
             stride::inference::CostModel::Options options;
             options.num_threads = threads;
             options.precision = precision;
             return stride::inference::CostModel::Load(path, options);
           }),
           "path"_a, "threads"_a = 1, "precision"_a = "fp32",
           "Loads and checks a weights file; `threads` serve each query (1..256); `precision`: "
           "'fp32' or 'bf16' dot products (fp32 where the CPU lacks bf16; see info).")
      .def("query", &Query, "elevation"_a, "resolution"_a, "origin"_a, "edges"_a,
           "normalized"_a = false,
           "Costs of a batch of edges [B, 6] (start x, y, yaw, goal x, y, yaw; map frame) on a "
           "height map (float32 [rows, cols], NaN-free; `resolution` m per cell; `origin` the "
           "centre of cell (0, 0)): float32 [B, 3] of time (s), energy (J), risk; with "
           "`normalized`, time and energy over the training maxima. The same as `stride infer`.")
      .def_property_readonly("info", &Info, "What the weights file declares.");

  m.def("terrain", &Terrain, "type"_a = py::none(), "difficulty"_a = py::none(), "seed"_a = 0,
        "config"_a = py::none(),
        "One random terrain, as `stride terrain`: a dict of the map's arrays (elevation, "
        "steppable: float32 [rows, cols]; resolution; origin) with its type, difficulty and seed. "
        "Type and difficulty not given are drawn from the seed.");
  m.def("plan", &Plan, "weights"_a, "map"_a, "start"_a, "goal"_a = py::none(), py::kw_only(),
        "robot"_a, "config"_a = py::none(), "seed"_a = py::none(), "threads"_a = 2,
        "shortest"_a = false, "exploration_path"_a = py::none(), "precision"_a = "fp32",
        "One planning query, as `stride plan`: the content of path.json as a dict. `map` is an "
        ".npz path or a dict of its arrays (what terrain() returns). `precision`: the cost "
        "network's dot products, 'fp32' or 'bf16' (fp32 where the CPU lacks bf16).");
  m.def("rollout", &Rollout, "robot"_a, "map"_a, "start"_a, "goal"_a, py::kw_only(),
        "trials"_a = 8, "seed"_a = 0, "config"_a = py::none(), "pushes"_a = true,
        "K disturbed trials of the simulated robot, as `stride rollout --json`: a dict of the "
        "trials and their labels.");
  m.def("navigate", &Navigate, "weights"_a, "map"_a, "start"_a, "goal"_a, py::kw_only(), "robot"_a,
        "planner"_a = "artplanner", "runs"_a = 5, "seed"_a = 0, "config"_a = py::none(),
        "rollout_config"_a = py::none(), "lookahead"_a = 0.4, "curvature_gain"_a = 0.3,
        "search_ahead"_a = 1.0, "threads"_a = 2,
        "Plan once with `planner` (artplanner, no_motion_cost, no_pruning, "
        "motion_cost_optimizer), then walk the path `runs` times with pushes, as `stride "
        "navigate --json`: a dict of the plan, every run and the summary.");
}
