#include "stride/terrain/render.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>

#include "stride/core/error.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::terrain {
namespace {

using Layer = HeightMap::Layer;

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

TEST(Render, CellsUnderACeilingArePaledAndOutlined) {
  // A flat map, a roof over cells [10, 30) x [10, 30) at 1 m.
  HeightMap plain(40, 40, 0.1, {0, 0}, 0.0f);
  plain.elevation()(0, 0) = 2.0f;  // a height range for the colour scale
  HeightMap roofed = plain;
  Layer& c = roofed.AddLayer("ceiling", std::numeric_limits<float>::quiet_NaN());
  c.block(10, 10, 20, 20).setConstant(1.0f);
  RenderOptions o;
  o.scale = 1;
  o.colour_bar = false;
  const cv::Mat a = RenderHeightMap(plain, o), b = RenderHeightMap(roofed, o);
  ASSERT_EQ(a.size(), b.size());
  const auto pixel = [](const cv::Mat& im, int i, int j) {
    return im.at<cv::Vec3b>(6 + 39 - j, 6 + i);  // cell (i, j): x across, y up, map at (6, 6)
  };
  EXPECT_EQ(pixel(b, 10, 20), cv::Vec3b(0, 140, 255));  // the roof's edge
  EXPECT_EQ(pixel(b, 29, 15), cv::Vec3b(0, 140, 255));
  int paler = 0, inside = 0;
  for (int i = 11; i < 29; ++i)
    for (int j = 11; j < 29; ++j, ++inside) {
      const cv::Vec3b p = pixel(a, i, j), q = pixel(b, i, j);
      if (q[0] + q[1] + q[2] > p[0] + p[1] + p[2] + 100) ++paler;
    }
  EXPECT_GT(paler, inside / 2);  // most of the roof pale, the rest striped
  for (int i = 0; i < 40; ++i)   // open cells as before
    EXPECT_EQ(pixel(a, i, 5), pixel(b, i, 5));
  // No roof anywhere, or marking turned off: the picture without the layer.
  o.mark_ceiling = false;
  EXPECT_EQ(cv::norm(RenderHeightMap(roofed, o), a, cv::NORM_INF), 0.0);
  o.mark_ceiling = true;
  c.setConstant(std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(cv::norm(RenderHeightMap(roofed, o), a, cv::NORM_INF), 0.0);
}

TEST(Render, AnOverhangsMapShowsItsRoofs) {
  const HeightMap m = GenerateTerrain(TerrainOptions{}, TerrainType::kOverhangs, 0.5, 1);
  RenderOptions o;
  o.scale = 1;
  o.colour_bar = false;
  const cv::Mat with = RenderHeightMap(m, o);
  o.mark_ceiling = false;
  const cv::Mat without = RenderHeightMap(m, o);
  const Layer& c = m.layer("ceiling");
  int roofed = 0, roofed_marked = 0;
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j) {
      const cv::Point p(6 + i, 6 + m.cols() - 1 - j);
      const bool differs = with.at<cv::Vec3b>(p) != without.at<cv::Vec3b>(p);
      if (std::isnan(c(i, j))) {
        ASSERT_FALSE(differs) << "open cell " << i << ", " << j;
      } else {
        ++roofed;
        roofed_marked += differs;
      }
    }
  // Every roofed cell is marked, but for the not-steppable hatching drawn over
  // some (beside the walls).
  EXPECT_GT(roofed, 1000);
  EXPECT_GT(roofed_marked, 0.8 * roofed);
}

}  // namespace
}  // namespace stride::terrain
