#include "stride/terrain/map_io.h"

#include <cmath>

#include "stride/core/error.h"
#include "stride/terrain/npz.h"

namespace stride::terrain {
namespace {

NpyArray LayerArray(const HeightMap::Layer& layer) {
  return NpyArray::From(
      DType::kFloat32,
      {static_cast<std::size_t>(layer.rows()), static_cast<std::size_t>(layer.cols())},
      layer.data());
}

const NpyArray& Require(const NpzArrays& arrays, const std::string& name, const std::string& path) {
  const auto it = arrays.find(name);
  if (it == arrays.end()) STRIDE_THROW_INPUT(path << ": map file has no '" << name << "' array");
  return it->second;
}

}  // namespace

void SaveHeightMap(const HeightMap& map, const std::string& path) {
  NpzArrays arrays;
  arrays[HeightMap::kElevation] = LayerArray(map.elevation());
  const double resolution = map.resolution();
  arrays["resolution"] = NpyArray::From(DType::kFloat64, {}, &resolution);
  const double origin[2] = {map.origin().x(), map.origin().y()};
  arrays["origin"] = NpyArray::From(DType::kFloat64, {2}, origin);
  for (const auto& name : map.LayerNames()) {
    if (name == "resolution" || name == "origin")
      STRIDE_THROW_INPUT(path << ": a layer may not be named '" << name << "'");
    arrays[name] = LayerArray(map.layer(name));
  }
  WriteNpz(path, arrays, /*compress=*/true);
}

HeightMap LoadHeightMap(const std::string& path) { return HeightMapFromArrays(ReadNpz(path), path); }

HeightMap HeightMapFromArrays(const NpzArrays& arrays, const std::string& path) {
  const NpyArray& elevation = Require(arrays, HeightMap::kElevation, path);
  const NpyArray& resolution = Require(arrays, "resolution", path);
  const NpyArray& origin = Require(arrays, "origin", path);

  if (elevation.shape.size() != 2 || elevation.shape[0] == 0 || elevation.shape[1] == 0)
    STRIDE_THROW_INPUT(path << ": 'elevation' must be a non-empty 2-D array, got "
                            << elevation.shape.size() << " dimension(s)");
  constexpr std::size_t kMaxSide = 1 << 15;
  if (elevation.shape[0] > kMaxSide || elevation.shape[1] > kMaxSide)
    STRIDE_THROW_INPUT(path << ": 'elevation' is " << elevation.shape[0] << " x "
                            << elevation.shape[1] << " cells; at most " << kMaxSide << " per side");
  if (resolution.Count() != 1 || resolution.shape.size() > 1)
    STRIDE_THROW_INPUT(path << ": 'resolution' must be a scalar");
  const double res = resolution.ToDoubles()[0];
  if (!(res > 0.0) || !std::isfinite(res))
    STRIDE_THROW_INPUT(path << ": 'resolution' must be a finite number > 0 (m per cell), got "
                            << res);
  if (origin.Count() != 2 || origin.shape.size() != 1)
    STRIDE_THROW_INPUT(path << ": 'origin' must be an array of 2 numbers (x, y of cell (0, 0), m)");
  const auto o = origin.ToDoubles();
  if (!std::isfinite(o[0]) || !std::isfinite(o[1]))
    STRIDE_THROW_INPUT(path << ": 'origin' must be finite, got (" << o[0] << ", " << o[1] << ")");

  const int rows = static_cast<int>(elevation.shape[0]);
  const int cols = static_cast<int>(elevation.shape[1]);
  HeightMap map(rows, cols, res, {o[0], o[1]});
  const auto to_layer = [&](const std::string& name, const NpyArray& a) {
    if (a.shape.size() != 2 || static_cast<int>(a.shape[0]) != rows ||
        static_cast<int>(a.shape[1]) != cols)
      STRIDE_THROW_INPUT(path << ": layer '" << name << "' must have the elevation's shape " << rows
                              << " x " << cols);
    const std::vector<float> values = a.ToFloats();
    return HeightMap::Layer(Eigen::Map<const HeightMap::Layer>(values.data(), rows, cols));
  };
  map.SetLayer(HeightMap::kElevation, to_layer(HeightMap::kElevation, elevation));
  // NaN means unknown; an infinite height is no measurement at all.
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j)
      if (const float v = map.elevation()(i, j); std::isinf(v))
        STRIDE_THROW_INPUT(path << ": 'elevation' cell (" << i << ", " << j << ") is " << v
                                << "; heights must be finite, or NaN for unknown");
  for (const auto& [name, array] : arrays) {
    if (name == HeightMap::kElevation || name == "resolution" || name == "origin") continue;
    map.SetLayer(name, to_layer(name, array));
  }
  return map;
}

}  // namespace stride::terrain
