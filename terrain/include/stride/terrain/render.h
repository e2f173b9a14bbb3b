#pragma once

// Pictures of height maps (OpenCV): shaded relief coloured by height, with a
// colour scale in metres. The picture is a map view: +x to the right, +y up.
// Unknown (NaN) cells are drawn as a magenta/black checkerboard; cells of
// the `steppable` layer that are 0 get a red hatching when asked for. Cells
// under an overhang (a finite `ceiling` layer value) are paled, as if seen
// through the roof, and the roof's edge is outlined in orange.

#include <string>
#include <vector>

#include "stride/terrain/height_map.h"

namespace cv {
class Mat;
}

namespace stride::terrain {

struct RenderOptions {
  /// Pixels per cell; 0 picks one so the map is about 400 pixels across.
  int scale{0};
  /// Hatch cells whose `steppable` layer is 0 (when the map has that layer).
  bool mark_unsteppable{true};
  /// Pale and outline cells with a finite `ceiling` (when the map has that layer).
  bool mark_ceiling{true};
  /// Draw the colour scale (metres) right of the map.
  bool colour_bar{true};
  /// A title written above the map (empty: none).
  std::string title;
};

/// Renders `map` into a BGR image.
cv::Mat RenderHeightMap(const HeightMap& map, const RenderOptions& options = {});

/// Pixels per cell RenderHeightMap uses for `map` with `options`.
int RenderScale(const HeightMap& map, const RenderOptions& options);
/// Where a map-frame position lands in RenderHeightMap's picture (pixel x, y),
/// for drawing on top of it.
Eigen::Vector2d MapToPixel(const HeightMap& map, const RenderOptions& options,
                           const Eigen::Vector2d& position);

/// Tiles images into a grid of `columns` (row by row), on a white background.
cv::Mat TileImages(const std::vector<cv::Mat>& images, int columns, int gap = 8);

/// Writes an image as PNG. @throws InputError if the file cannot be written.
void WritePng(const std::string& path, const cv::Mat& image);

/// RenderHeightMap + WritePng.
void SaveHeightMapPng(const HeightMap& map, const std::string& path,
                      const RenderOptions& options = {});

}  // namespace stride::terrain
