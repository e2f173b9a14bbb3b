// `stride terrain`: one random terrain to .npz (+ .png), or the gallery of every type.

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <opencv2/core.hpp>

#include "commands.h"
#include "stride/core/error.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/render.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::app {
namespace {

struct TerrainArgs {
  std::string config;
  std::uint64_t seed{0};
  std::string type;
  double difficulty{std::numeric_limits<double>::quiet_NaN()};
  std::string out;
  std::string png;
  std::string gallery;
  bool json{false};
};

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

void RunGallery(const TerrainArgs& a, const terrain::TerrainOptions& options) {
  if (!EndsWith(a.gallery, ".png"))
    STRIDE_THROW_INPUT("--gallery: expected a path ending in .png, got '" << a.gallery << "'");
  const double difficulties[3] = {0.0, 0.5, 1.0};
  std::vector<cv::Mat> panels;
  terrain::RenderOptions render;
  render.scale = 1;
  const auto& types = terrain::AllTerrainTypes();
  const bool tty = isatty(fileno(stderr)) && !a.json;
  for (std::size_t t = 0; t < types.size(); ++t) {
    for (double d : difficulties) {
      const terrain::HeightMap map = terrain::GenerateTerrain(options, types[t], d, a.seed);
      char title[64];
      std::snprintf(title, sizeof(title), "%s  d=%.1f", terrain::TerrainTypeName(types[t]), d);
      render.title = title;
      panels.push_back(terrain::RenderHeightMap(map, render));
    }
    if (tty) std::cerr << "\rgallery: " << t + 1 << "/" << types.size() << " types" << std::flush;
  }
  if (tty) std::cerr << "\n";
  terrain::WritePng(a.gallery, terrain::TileImages(panels, 6));
  if (a.json) {
    PrintJson({{"gallery", a.gallery},
               {"types", types.size()},
               {"difficulties", {0.0, 0.5, 1.0}},
               {"seed", a.seed}});
  } else {
    std::cout << "wrote " << a.gallery << " (" << types.size() << " types x 3 difficulties, seed "
              << a.seed << "; hatched: not steppable; pale, outlined orange: under a ceiling)\n";
  }
}

void Run(const TerrainArgs& a) {
  const terrain::TerrainOptions options =
      a.config.empty() ? terrain::TerrainOptions{} : terrain::TerrainOptions::LoadFile(a.config);
  if (!a.gallery.empty()) {
    if (!a.out.empty() || !a.png.empty())
      STRIDE_THROW_INPUT("--gallery cannot be combined with --out or --png");
    RunGallery(a, options);
    return;
  }
  if (a.out.empty()) STRIDE_THROW_INPUT("--out is required (or --gallery FILE.png)");
  if (!EndsWith(a.out, ".npz"))
    STRIDE_THROW_INPUT("--out: expected a path ending in .npz, got '" << a.out << "'");
  if (!a.png.empty() && !EndsWith(a.png, ".png"))
    STRIDE_THROW_INPUT("--png: expected a path ending in .png, got '" << a.png << "'");

  // Type and difficulty not given: drawn from the seed, so a seed alone names a terrain.
  const terrain::TerrainChoice choice = terrain::ChooseTerrain(a.type, a.difficulty, a.seed);
  const terrain::TerrainType type = choice.type;
  const double d = choice.difficulty;
  const terrain::HeightMap map = terrain::GenerateTerrain(options, type, d, a.seed);
  terrain::SaveHeightMap(map, a.out);
  if (!a.png.empty()) {
    terrain::RenderOptions render;
    char title[96];
    std::snprintf(title, sizeof(title), "%s  d=%.2f  seed %llu", terrain::TerrainTypeName(type), d,
                  static_cast<unsigned long long>(a.seed));
    render.title = title;
    terrain::SaveHeightMapPng(map, a.png, render);
  }
  const auto [lo, hi] = map.ElevationRange();
  const double steppable = map.layer("steppable").cast<double>().mean();
  // Share of cells under an overhang; only maps with a `ceiling` layer report it.
  const bool has_ceiling = map.HasLayer("ceiling");
  const double roofed =
      has_ceiling ? map.layer("ceiling").array().isNaN().cast<double>().mean() : 0.0;
  const double ceiling_fraction = 1.0 - roofed;
  if (a.json) {
    nlohmann::json j = {{"type", terrain::TerrainTypeName(type)},
                        {"difficulty", d},
                        {"seed", a.seed},
                        {"rows", map.rows()},
                        {"cols", map.cols()},
                        {"resolution", map.resolution()},
                        {"origin", {map.origin().x(), map.origin().y()}},
                        {"elevation_range", {lo, hi}},
                        {"steppable_fraction", steppable},
                        {"out", a.out},
                        {"png", a.png.empty() ? nlohmann::json(nullptr) : nlohmann::json(a.png)}};
    if (has_ceiling) j["ceiling_fraction"] = ceiling_fraction;
    PrintJson(j);
  } else {
    char roof[48] = "";
    if (has_ceiling)
      std::snprintf(roof, sizeof(roof), ", %.0f%% under a ceiling", 100 * ceiling_fraction);
    std::printf(
        "%s d=%.2f seed %llu: %d x %d cells at %.3g m, heights %.3f..%.3f m, %.0f%% steppable%s "
        "-> %s%s%s\n",
        terrain::TerrainTypeName(type), d, static_cast<unsigned long long>(a.seed), map.rows(),
        map.cols(), map.resolution(), lo, hi, 100 * steppable, roof, a.out.c_str(),
        a.png.empty() ? "" : ", ", a.png.c_str());
  }
}

}  // namespace

void RegisterTerrainCommand(CLI::App& root) {
  auto args = std::make_shared<TerrainArgs>();
  CLI::App* cmd =
      root.add_subcommand("terrain", "Generate a random terrain (height map + steppable layer)");
  cmd->footer("Types: " + terrain::TerrainTypeList() +
              ".\nWithout --type/--difficulty both are drawn from the seed (the type among "
              "all but overhangs,\nwhich is chosen by name: its maps add a 'ceiling' layer, "
              "the underside of each roof).\n"
              "Examples:\n  stride terrain --type stairs --difficulty 0.5 --seed 1 --out t.npz "
              "--png t.png\n"
              "  stride terrain --gallery gallery.png");
  cmd->add_option(
      "--config", args->config,
      "Terrain config (YAML, a 'terrain' section; default: built-in = configs/terrain.yaml)");
  cmd->add_option("--seed", args->seed, "Random seed (default 0)");
  cmd->add_option("--type", args->type, "Terrain type (see the list below)");
  cmd->add_option("--difficulty", args->difficulty, "Difficulty in [0, 1]");
  cmd->add_option(
      "--out", args->out,
      "Output map (.npz: elevation, resolution, origin, steppable; overhangs: ceiling)");
  cmd->add_option("--png", args->png, "Also write a picture of the map (.png)");
  cmd->add_option("--gallery", args->gallery,
                  "Instead: draw every type at d = 0, 0.5, 1 into one .png");
  cmd->add_flag("--json", args->json, "Print the result as JSON");
  cmd->callback([args] { Run(*args); });
}

}  // namespace stride::app
