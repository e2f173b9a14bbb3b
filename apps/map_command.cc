// `stride map info`: what a map file holds, checked as every command that reads maps checks it.

#include <cmath>
#include <cstdio>

#include "commands.h"
#include "stride/core/error.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/render.h"

namespace stride::app {
namespace {

struct MapInfoArgs {
  std::string map;
  std::string png;
  bool json{false};
};

void RunInfo(const MapInfoArgs& a) {
  const terrain::HeightMap map = terrain::LoadHeightMap(a.map);
  const auto [lo, hi] = map.ElevationRange();
  const auto& e = map.elevation();
  const long unknown =
      static_cast<long>(e.unaryExpr([](float v) { return std::isnan(v) ? 1.0f : 0.0f; }).sum());
  nlohmann::json layers = nlohmann::json::object();
  for (const auto& name : map.LayerNames()) {
    const auto& l = map.layer(name);
    double sum = 0;
    long known = 0;
    for (Eigen::Index k = 0; k < l.size(); ++k)
      if (!std::isnan(l.data()[k])) sum += l.data()[k], ++known;
    layers[name] = {{"mean", known ? nlohmann::json(sum / known) : nlohmann::json(nullptr)}};
  }
  if (!a.png.empty()) {
    terrain::RenderOptions render;
    render.title = a.map;
    terrain::SaveHeightMapPng(map, a.png, render);
  }
  if (a.json) {
    PrintJson(
        {{"map", a.map},
         {"rows", map.rows()},
         {"cols", map.cols()},
         {"resolution", map.resolution()},
         {"origin", {map.origin().x(), map.origin().y()}},
         {"size", {map.Size().x(), map.Size().y()}},
         {"elevation_range", std::isnan(lo) ? nlohmann::json(nullptr) : nlohmann::json({lo, hi})},
         {"unknown_cells", unknown},
         {"layers", layers}});
    return;
  }
  std::printf("%s: %d x %d cells at %.4g m (%.3g x %.3g m), origin (%.3f, %.3f)\n", a.map.c_str(),
              map.rows(), map.cols(), map.resolution(), map.Size().x(), map.Size().y(),
              map.origin().x(), map.origin().y());
  if (std::isnan(lo)) {
    std::printf("  elevation: all unknown\n");
  } else {
    std::printf("  elevation: %.3f .. %.3f m, %ld unknown cells\n", lo, hi, unknown);
  }
  for (const auto& name : map.LayerNames())
    std::printf("  layer %s: mean %s\n", name.c_str(), layers[name]["mean"].dump().c_str());
  if (!a.png.empty()) std::printf("  picture: %s\n", a.png.c_str());
}

}  // namespace

void RegisterMapCommand(CLI::App& root) {
  CLI::App* map = root.add_subcommand("map", "Inspect map files (.npz)");
  map->require_subcommand(1);
  auto args = std::make_shared<MapInfoArgs>();
  CLI::App* info = map->add_subcommand(
      "info", "Check a map file and print its size, resolution, range and layers");
  info->add_option("map", args->map, "Map file (.npz: elevation, resolution, origin, extra layers)")
      ->required();
  info->add_option("--png", args->png, "Also draw the map into this .png");
  info->add_flag("--json", args->json, "Print the result as JSON");
  info->callback([args] { RunInfo(*args); });
}

}  // namespace stride::app
