#include "stride/terrain/render.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/core.hpp>

#include "stride/core/error.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::terrain {
namespace {

TEST(Render, UnknownCellsAreMarkedAndTheMapIsAMapView) {
  HeightMap m(20, 10, 0.1, {0, 0}, 0.0f);
  m.elevation()(0, 0) = std::numeric_limits<float>::quiet_NaN();
  RenderOptions o;
  o.scale = 1;
  o.colour_bar = false;
  const cv::Mat im = RenderHeightMap(m, o);
  // Map view: x (20 rows) runs across, y (10 cols) up; the map sits at (6, 6).
  ASSERT_GE(im.cols, 20 + 12);
  const cv::Vec3b unknown = im.at<cv::Vec3b>(6 + 9, 6 + 0);  // cell (0, 0): bottom left
  const cv::Vec3b known = im.at<cv::Vec3b>(6 + 0, 6 + 19);   // cell (19, 9): top right
  EXPECT_TRUE(unknown == cv::Vec3b(255, 0, 255) || unknown == cv::Vec3b(0, 0, 0));
  EXPECT_NE(known, unknown);
}

TEST(Render, WritesAPngAndRejectsAnUnwritablePath) {
  const HeightMap m = GenerateTerrain(TerrainOptions{}, TerrainType::kStairs, 0.5, 1);
  const auto path = std::filesystem::temp_directory_path() / "stride_render_test.png";
  SaveHeightMapPng(m, path.string());
  EXPECT_GT(std::filesystem::file_size(path), 1000u);
  std::filesystem::remove(path);
  EXPECT_THROW(SaveHeightMapPng(m, "/nonexistent-dir/x.png"), InputError);
}

}  // namespace
}  // namespace stride::terrain
