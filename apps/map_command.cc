// `stride map info`: what a map file holds, checked as every command that reads maps checks it.
// `stride map from-cloud`: point clouds and their sensor origins into a height map
// (mapping/cloud_mapper.h), and `stride bench from-cloud` (bench/cloud_map_bench.cc).
// `stride map from-image`: a grey-level elevation image (a height-map PNG) into a map file.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "../bench/cloud_map_bench.h"
#include "commands.h"
#include "stride/core/error.h"
#include "stride/mapping/cloud_mapper.h"
#include "stride/mapping/point_cloud.h"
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

struct FromCloudArgs {
  std::vector<std::string> clouds;
  std::vector<std::string> origins;
  double resolution{std::numeric_limits<double>::quiet_NaN()};  // NaN: the config's
  std::string out;
  std::string png;
  std::string config;
  bool no_ceiling_filter{false};
  bool no_virtual_surfaces{false};
  bool no_overhang_rule{false};
  bool json{false};
};

// "x,y,z": three finite numbers.
Eigen::Vector3d ParsePoint(const std::string& text, const std::string& flag) {
  Eigen::Vector3d v;
  std::stringstream in(text);
  std::string item;
  int n = 0;
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (n >= 3 || item.empty() || end != item.c_str() + item.size() || !std::isfinite(x))
      STRIDE_THROW_INPUT(flag << ": expected x,y,z (three finite numbers, m), got '" << text
                              << "'");
    v[n++] = x;
  }
  if (n != 3 || (!text.empty() && text.back() == ','))
    STRIDE_THROW_INPUT(flag << ": expected x,y,z (three finite numbers, m), got '" << text << "'");
  return v;
}

nlohmann::json Range(float lo, float hi) {
  return std::isnan(lo) ? nlohmann::json(nullptr) : nlohmann::json({lo, hi});
}

void RunFromCloud(const FromCloudArgs& a) {
  mapping::CloudMapperOptions options;
  if (!a.config.empty()) options = mapping::CloudMapperOptions::LoadFile(a.config);
  if (!std::isnan(a.resolution)) {
    if (!(a.resolution > 0) || !std::isfinite(a.resolution))
      STRIDE_THROW_INPUT("--resolution: expected a number > 0 (m per cell), got " << a.resolution);
    options.resolution = a.resolution;
  }
  if (a.no_ceiling_filter) options.ceiling_filter.enabled = false;
  if (a.no_virtual_surfaces) options.virtual_surfaces.enabled = false;
  if (a.no_overhang_rule) options.overhang.enabled = false;
  options.Validate();
  if (a.clouds.size() != a.origins.size())
    STRIDE_THROW_INPUT("--cloud and --origin come in pairs (one sensor origin per scan): got "
                       << a.clouds.size() << " --cloud and " << a.origins.size() << " --origin");

  std::vector<Eigen::Vector3d> origins;
  for (const auto& o : a.origins) origins.push_back(ParsePoint(o, "--origin"));
  std::vector<mapping::PointCloud> clouds(a.clouds.size());
  std::vector<mapping::CloudFileStats> files(a.clouds.size());
  for (std::size_t k = 0; k < a.clouds.size(); ++k)
    clouds[k] = mapping::LoadPointCloud(a.clouds[k], &files[k]);
  std::vector<mapping::ScanView> scans;
  for (std::size_t k = 0; k < clouds.size(); ++k) scans.push_back({clouds[k], origins[k]});

  mapping::CloudMapStats stats;
  const terrain::HeightMap map = mapping::MapPointClouds(scans, options, std::nullopt, &stats);
  terrain::SaveHeightMap(map, a.out);
  if (!a.png.empty()) {
    terrain::RenderOptions render;
    render.title = a.out;
    terrain::SaveHeightMapPng(map, a.png, render);
  }

  std::size_t read = 0, non_finite = 0;
  nlohmann::json scan_list = nlohmann::json::array();
  for (std::size_t k = 0; k < files.size(); ++k) {
    read += files[k].points_in_file;
    non_finite += files[k].non_finite;
    scan_list.push_back({{"cloud", a.clouds[k]},
                         {"origin", {origins[k].x(), origins[k].y(), origins[k].z()}},
                         {"points", files[k].points_in_file},
                         {"non_finite", files[k].non_finite}});
  }
  const double half = 0.5 * map.resolution();
  const double x0 = map.origin().x() - half, y0 = map.origin().y() - half;
  const double x1 = x0 + map.Size().x(), y1 = y0 + map.Size().y();
  const auto [lo, hi] = map.ElevationRange();
  if (a.json) {
    nlohmann::json out = {{"scans", scan_list},
                          {"points_read", read},
                          {"non_finite", non_finite},
                          {"kept", stats.kept},
                          {"ceiling_filtered", stats.ceiling_filtered},
                          {"overhang_dropped", stats.overhang_dropped},
                          {"rows", map.rows()},
                          {"cols", map.cols()},
                          {"resolution", map.resolution()},
                          {"origin", {map.origin().x(), map.origin().y()}},
                          {"extent", {{x0, x1}, {y0, y1}}},
                          {"elevation_range", Range(lo, hi)},
                          {"observed_cells", stats.observed_cells},
                          {"upper_bound_cells", stats.bounded_cells},
                          {"virtual_surface_cells", stats.virtual_cells},
                          {"ceiling_cells", stats.ceiling_cells},
                          {"layers", map.LayerNames()},
                          {"out", a.out}};
    if (!a.png.empty()) out["png"] = a.png;
    PrintJson(out);
    return;
  }
  std::printf(
      "%zu scan(s): %zu points read (%zu non-finite dropped), %zu kept, %zu filtered as "
      "ceiling, %zu dropped as overhang\n",
      scans.size(), read, non_finite, stats.kept, stats.ceiling_filtered, stats.overhang_dropped);
  std::printf("map %s: %d x %d cells at %.4g m, x %.3f .. %.3f m, y %.3f .. %.3f m\n",
              a.out.c_str(), map.rows(), map.cols(), map.resolution(), x0, x1, y0, y1);
  if (std::isnan(lo))
    std::printf("  elevation: all unknown\n");
  else
    std::printf("  elevation: %.3f .. %.3f m\n", lo, hi);
  std::printf("  observed cells: %zu of %d\n", stats.observed_cells, map.rows() * map.cols());
  if (options.virtual_surfaces.enabled)
    std::printf("  upper bounds: %zu cells, virtual surfaces: %zu cells, ceiling: %zu cells\n",
                stats.bounded_cells, stats.virtual_cells, stats.ceiling_cells);
  if (!a.png.empty()) std::printf("  picture: %s\n", a.png.c_str());
}

struct FromImageArgs {
  std::string image;
  double resolution{0.04};
  double min_height{std::numeric_limits<double>::quiet_NaN()};
  double max_height{std::numeric_limits<double>::quiet_NaN()};
  std::string out;
  std::string png;
  bool json{false};
};

// An elevation image as grid_map's image_to_gridmap demo reads one: grey
// level v of an 8- or 16-bit image (colour converted to grey) is the height
// min + (max - min) v / v_max, so black is min and white max; where a
// 4-channel image's alpha is below half its full scale the cell is unknown
// (NaN). Pixel (row r, column c) is cell (r, c): image rows run along +x,
// columns along +y (DESIGN.md's map frame), and the map is centred on the
// origin of the map frame, as generated terrains are. (grid_map's converter
// puts row 0 at +x and column 0 at +y instead: the same picture turned by
// 180 degrees about z, not mirrored.)
terrain::HeightMap MapFromImage(const FromImageArgs& a, int* bits, int* channels) {
  if (!(a.resolution > 0) || !std::isfinite(a.resolution))
    STRIDE_THROW_INPUT("--resolution: expected a number > 0 (m per cell), got " << a.resolution);
  if (!std::isfinite(a.min_height) || !std::isfinite(a.max_height) ||
      !(a.min_height < a.max_height))
    STRIDE_THROW_INPUT(
        "--min-height, --max-height: expected finite heights (m) with min < max, got "
        << a.min_height << " and " << a.max_height);
  std::error_code ec;
  const auto status = std::filesystem::status(a.image, ec);
  if (!std::filesystem::exists(status))
    STRIDE_THROW_INPUT(a.image << ": cannot read: no such file");
  if (std::filesystem::is_directory(status))
    STRIDE_THROW_INPUT(a.image << ": cannot read: is a directory");
  const cv::Mat image = cv::imread(a.image, cv::IMREAD_UNCHANGED);
  if (image.empty())
    STRIDE_THROW_INPUT(a.image << ": cannot read as an image (expected a PNG or another format "
                                  "OpenCV reads, 8- or 16-bit)");
  if (image.depth() != CV_8U && image.depth() != CV_16U)
    STRIDE_THROW_INPUT(a.image << ": expected 8- or 16-bit pixels, got OpenCV depth "
                               << image.depth());
  if (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)
    STRIDE_THROW_INPUT(a.image << ": expected 1 (grey), 3 (colour) or 4 (colour and alpha) "
                                  "channels, got "
                               << image.channels());
  *bits = image.depth() == CV_8U ? 8 : 16;
  *channels = image.channels();
  const double full = image.depth() == CV_8U ? 255.0 : 65535.0;
  cv::Mat pixels;
  image.convertTo(pixels, CV_32F);  // grey from colour without rounding
  cv::Mat grey, alpha;
  if (image.channels() == 1) {
    grey = pixels;
  } else if (image.channels() == 3) {
    cv::cvtColor(pixels, grey, cv::COLOR_BGR2GRAY);
  } else {
    cv::cvtColor(pixels, grey, cv::COLOR_BGRA2GRAY);
    cv::extractChannel(pixels, alpha, 3);
  }
  const double res = a.resolution;
  terrain::HeightMap map(image.rows, image.cols, res,
                         {-(image.rows - 1) * res / 2.0, -(image.cols - 1) * res / 2.0});
  const double span = a.max_height - a.min_height;
  for (int i = 0; i < image.rows; ++i)
    for (int j = 0; j < image.cols; ++j)
      map.elevation()(i, j) =
          !alpha.empty() && alpha.at<float>(i, j) < full / 2
              ? std::numeric_limits<float>::quiet_NaN()
              : static_cast<float>(a.min_height + span * (grey.at<float>(i, j) / full));
  return map;
}

void RunFromImage(const FromImageArgs& a) {
  int bits = 0, channels = 0;
  const terrain::HeightMap map = MapFromImage(a, &bits, &channels);
  terrain::SaveHeightMap(map, a.out);
  if (!a.png.empty()) {
    terrain::RenderOptions render;
    render.title = a.out;
    terrain::SaveHeightMapPng(map, a.png, render);
  }
  const auto [lo, hi] = map.ElevationRange();
  const auto& e = map.elevation();
  const long unknown =
      static_cast<long>(e.unaryExpr([](float v) { return std::isnan(v) ? 1.0f : 0.0f; }).sum());
  if (a.json) {
    nlohmann::json out = {{"image", a.image},
                          {"bits", bits},
                          {"channels", channels},
                          {"rows", map.rows()},
                          {"cols", map.cols()},
                          {"resolution", map.resolution()},
                          {"origin", {map.origin().x(), map.origin().y()}},
                          {"size", {map.Size().x(), map.Size().y()}},
                          {"height_range", {a.min_height, a.max_height}},
                          {"elevation_range", Range(lo, hi)},
                          {"unknown_cells", unknown},
                          {"out", a.out}};
    if (!a.png.empty()) out["png"] = a.png;
    PrintJson(out);
    return;
  }
  std::printf("%s: %d x %d pixels, %d-bit, %d channel(s)\n", a.image.c_str(), map.rows(),
              map.cols(), bits, channels);
  std::printf("map %s: %d x %d cells at %.4g m (%.3g x %.3g m), origin (%.3f, %.3f)\n",
              a.out.c_str(), map.rows(), map.cols(), map.resolution(), map.Size().x(),
              map.Size().y(), map.origin().x(), map.origin().y());
  if (std::isnan(lo))
    std::printf("  elevation: all unknown\n");
  else
    std::printf("  elevation: %.3f .. %.3f m, %ld unknown cells\n", lo, hi, unknown);
  if (!a.png.empty()) std::printf("  picture: %s\n", a.png.c_str());
}

}  // namespace

void RegisterMapCommand(CLI::App& root) {
  CLI::App* map = root.add_subcommand(
      "map", "Inspect map files (.npz), or make one from point clouds or an image");
  map->require_subcommand(1);
  auto args = std::make_shared<MapInfoArgs>();
  CLI::App* info = map->add_subcommand(
      "info", "Check a map file and print its size, resolution, range and layers");
  info->add_option("map", args->map, "Map file (.npz: elevation, resolution, origin, extra layers)")
      ->required();
  info->add_option("--png", args->png, "Also draw the map into this .png");
  info->add_flag("--json", args->json, "Print the result as JSON");
  info->callback([args] { RunInfo(*args); });

  auto cloud = std::make_shared<FromCloudArgs>();
  CLI::App* from = map->add_subcommand(
      "from-cloud",
      "Map point clouds (.pcd, .npy) seen from known sensor origins into a height map: ceiling "
      "filter, overhang rule, upper bounds and virtual surfaces");
  from->add_option("--cloud", cloud->clouds,
                   "Point cloud in the map frame (.pcd ascii/binary, or .npy N x 3); repeat "
                   "with --origin for several scans")
      ->required()
      ->allow_extra_args(false);
  from->add_option("--origin", cloud->origins,
                   "Sensor origin x,y,z (m, map frame) of the --cloud of the same position")
      ->required()
      ->allow_extra_args(false);
  from->add_option("--resolution", cloud->resolution, "m per cell (default: the config's, 0.04)");
  from->add_option("--out", cloud->out, "Map file to write (.npz)")->required();
  from->add_option("--png", cloud->png, "Also draw the map into this .png");
  from->add_option("--config", cloud->config,
                   "Mapper settings (YAML with a `mapping` section, e.g. configs/mapping.yaml)");
  from->add_flag("--no-ceiling-filter", cloud->no_ceiling_filter,
                 "Keep points above the rising ceiling threshold");
  from->add_flag("--no-virtual-surfaces", cloud->no_virtual_surfaces,
                 "Write no upper_bound or virtual_surface layer");
  from->add_flag("--no-overhang-rule", cloud->no_overhang_rule,
                 "Keep points that lie above a ray through their cell");
  from->add_flag("--json", cloud->json, "Print the result as JSON");
  from->callback([cloud] { RunFromCloud(*cloud); });

  auto img = std::make_shared<FromImageArgs>();
  CLI::App* from_image = map->add_subcommand(
      "from-image",
      "Make a map from an elevation image: grey level (8 or 16 bit; colour is converted to grey) "
      "linear from --min-height (black) to --max-height (white); alpha below half is unknown. "
      "Pixel (row, column) is cell (i, j): rows along +x, columns along +y; the map is centred "
      "on the origin");
  from_image->add_option("image", img->image, "Elevation image (.png, 8- or 16-bit)")->required();
  from_image->add_option("--resolution", img->resolution, "m per cell (pixel side)")
      ->capture_default_str();
  from_image->add_option("--min-height", img->min_height, "Height of black (m)")->required();
  from_image->add_option("--max-height", img->max_height, "Height of white (m)")->required();
  from_image->add_option("--out", img->out, "Map file to write (.npz)")->required();
  from_image->add_option("--png", img->png, "Also draw the map into this .png");
  from_image->add_flag("--json", img->json, "Print the result as JSON");
  from_image->callback([img] { RunFromImage(*img); });

  RegisterCloudMapBench(root);
}

}  // namespace stride::app
