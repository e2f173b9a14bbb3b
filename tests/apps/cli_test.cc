// The `stride` program as a user meets it: --help, --version, exit codes
// (0 success, 2 bad input, 1 internal failure) and clear messages.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "stride/terrain/map_io.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;

using Result = stride::testing::CommandResult;
using stride::testing::RunStride;

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stride_cli_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST_F(Cli, HelpAndVersionExitZero) {
  Result r = RunStride("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.output.find("terrain"), std::string::npos);
  r = RunStride("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.output.find("stride "), std::string::npos);
  for (const char* sub : {"terrain", "map", "map info", "map from-image"}) {
    r = RunStride(std::string(sub) + " --help");
    EXPECT_EQ(r.code, 0) << sub;
    EXPECT_NE(r.output.find("Usage"), std::string::npos) << sub << ": " << r.output;
  }
}

TEST_F(Cli, NoOrUnknownSubcommandOrFlagIsExitTwo) {
  EXPECT_EQ(RunStride("").code, 2);
  EXPECT_EQ(RunStride("frobnicate").code, 2);
  EXPECT_EQ(RunStride("terrain --no-such-flag").code, 2);
  EXPECT_EQ(RunStride("terrain --seed notanumber --out " + P("t.npz")).code, 2);
}

TEST_F(Cli, TerrainWritesMapAndPictureAndJson) {
  const Result r = RunStride("terrain --type stairs --difficulty 0.5 --seed 1 --out " + P("t.npz") +
                             " --png " + P("t.png") + " --json");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("\"type\":\"stairs\""), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"rows\":200"), std::string::npos) << r.output;
  EXPECT_GT(fs::file_size(P("t.npz")), 1000u);
  EXPECT_GT(fs::file_size(P("t.png")), 1000u);
  const Result info = RunStride("map info " + P("t.npz") + " --json");
  ASSERT_EQ(info.code, 0) << info.output;
  EXPECT_NE(info.output.find("\"steppable\""), std::string::npos) << info.output;
}

TEST_F(Cli, SameSeedSameBytesAcrossRuns) {
  ASSERT_EQ(RunStride("terrain --type mixed --difficulty 0.8 --seed 9 --out " + P("a.npz")).code,
            0);
  ASSERT_EQ(RunStride("terrain --type mixed --difficulty 0.8 --seed 9 --out " + P("b.npz")).code,
            0);
  std::ifstream a(P("a.npz"), std::ios::binary), b(P("b.npz"), std::ios::binary);
  const std::string sa((std::istreambuf_iterator<char>(a)), {}),
      sb((std::istreambuf_iterator<char>(b)), {});
  EXPECT_EQ(sa, sb);
}

TEST_F(Cli, BadInputIsExitTwoWithAClearMessage) {
  Result r = RunStride("terrain --type lava --seed 1 --out " + P("t.npz"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("unknown terrain type 'lava'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stairs"), std::string::npos) << r.output;  // lists the valid ones

  r = RunStride("terrain --type rough --difficulty 1.5 --seed 1 --out " + P("t.npz"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("difficulty: expected a number in [0, 1], got 1.5"), std::string::npos)
      << r.output;

  r = RunStride("terrain --type rough --difficulty -0.1 --seed 1 --out " + P("t.npz"));
  EXPECT_EQ(r.code, 2);

  std::ofstream(P("bad.yaml")) << "terrain:\n  map:\n    resolutoin: 0.05\n";
  r = RunStride("terrain --config " + P("bad.yaml") + " --out " + P("t.npz"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("terrain.map.resolutoin"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("bad.yaml"), std::string::npos) << r.output;

  r = RunStride("terrain --config " + P("missing.yaml") + " --out " + P("t.npz"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("cannot read"), std::string::npos) << r.output;

  r = RunStride("terrain --seed 1 --out " + P("no/such/dir/t.npz"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("cannot write"), std::string::npos) << r.output;

  r = RunStride("terrain --seed 1 --out " + P("t.npz") + " --png " + P("no/such/dir/t.png"));
  EXPECT_EQ(r.code, 2);

  r = RunStride("terrain --seed 1 --out " + P("t.txt"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find(".npz"), std::string::npos) << r.output;

  r = RunStride("terrain --seed 1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--out is required"), std::string::npos) << r.output;
}

TEST_F(Cli, UnreadableOrMalformedMapFileIsExitTwo) {
  Result r = RunStride("map info " + P("missing.npz"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("cannot read"), std::string::npos) << r.output;
  std::ofstream(P("garbage.npz")) << "not a zip archive at all";
  r = RunStride("map info " + P("garbage.npz"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("garbage.npz"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("internal"), std::string::npos) << r.output;
}

TEST_F(Cli, GalleryDrawsEveryType) {
  const Result r = RunStride("terrain --gallery " + P("g.png"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_GT(fs::file_size(P("g.png")), 10000u);
  EXPECT_EQ(RunStride("terrain --gallery " + P("g.png") + " --out " + P("t.npz")).code, 2);
}

// Issue 16: maps no command can use fail at once, exit 2, naming the problem.
TEST_F(Cli, InfiniteOrTooFineMapsAreExitTwoNamingTheProblem) {
  const std::string robot = " --robot " STRIDE_SOURCE_DIR "/configs/robots/anymal_c.yaml";
  stride::terrain::HeightMap inf(60, 60, 0.04, {0, 0}, 0.0f);
  inf.elevation()(5, 6) = std::numeric_limits<float>::infinity();
  stride::terrain::SaveHeightMap(inf, P("inf.npz"));
  Result r = RunStride("map info " + P("inf.npz"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("cell (5, 6) is inf"), std::string::npos) << r.output;
  r = RunStride("plan --shortest --map " + P("inf.npz") + " --start 1,1,0 --goal 2,2,0" + robot);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("cell (5, 6) is inf"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("inpaint"), std::string::npos) << r.output;

  stride::terrain::HeightMap fine(300, 300, 1e-4, {0, 0}, 0.0f);
  stride::terrain::SaveHeightMap(fine, P("fine.npz"));
  r = RunStride("plan --shortest --map " + P("fine.npz") +
                " --start 0.005,0.005,0 --goal 0.02,0.02,0" + robot);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("resolution"), std::string::npos) << r.output;
}

// Issue 16: a failed plan's picture still shows where start and goal were.
TEST_F(Cli, NoPathPictureHasStartAndGoalMarkers) {
  stride::terrain::HeightMap map(100, 100, 0.04, {0, 0}, 0.0f);
  map.AddLayer("steppable", 1.0f);
  for (int i = 40; i < 61; ++i)  // a 0.84 m deep gap across the map
    for (int j = 0; j < 100; ++j)
      map.elevation()(i, j) = -1.0f, map.layer("steppable")(i, j) = 0.0f;
  stride::terrain::SaveHeightMap(map, P("gap.npz"));
  const Result r =
      RunStride("plan --shortest --map " + P("gap.npz") + " --start 0.6,2,0 --goal 3.4,2,0 --png " +
                P("gap.png") + " --robot " STRIDE_SOURCE_DIR "/configs/robots/anymal_c.yaml");
  ASSERT_EQ(r.code, 0) << r.output;
  ASSERT_NE(r.output.find("no_path"), std::string::npos) << r.output;
  const cv::Mat im = cv::imread(P("gap.png"), cv::IMREAD_COLOR);
  ASSERT_FALSE(im.empty());
  int start = 0, goal = 0;
  for (int y = 0; y < im.rows; ++y)
    for (int x = 0; x < im.cols; ++x) {
      const cv::Vec3b p = im.at<cv::Vec3b>(y, x);
      start += p == cv::Vec3b(60, 200, 60);
      goal += p == cv::Vec3b(200, 40, 200);
    }
  EXPECT_GT(start, 10);
  EXPECT_GT(goal, 10);
}

// Issue 16: an elevation image into a map file. Grey levels run linearly from
// --min-height (black) to --max-height (white); pixel (row, column) is cell
// (i, j); alpha below half makes a cell unknown.
TEST_F(Cli, MapFromImageMapsGreyLevelsToHeightsAndAlphaToUnknown) {
  cv::Mat grey(4, 6, CV_8UC1, cv::Scalar(0));
  grey.at<uchar>(0, 5) = 255;
  grey.at<uchar>(3, 0) = 51;
  grey.at<uchar>(2, 1) = 102;
  ASSERT_TRUE(cv::imwrite(P("grey.png"), grey));
  Result r = RunStride("map from-image " + P("grey.png") +
                       " --resolution 0.05 --min-height -1 --max-height 2 --out " + P("grey.npz") +
                       " --png " + P("grey_map.png") + " --json");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("\"rows\":4"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"bits\":8"), std::string::npos) << r.output;
  EXPECT_GT(fs::file_size(P("grey_map.png")), 100u);
  stride::terrain::HeightMap m = stride::terrain::LoadHeightMap(P("grey.npz"));
  ASSERT_EQ(m.rows(), 4);
  ASSERT_EQ(m.cols(), 6);
  EXPECT_DOUBLE_EQ(m.resolution(), 0.05);
  // Centred on the map frame's origin, as generated terrains are.
  EXPECT_NEAR(m.origin().x(), -0.075, 1e-12);
  EXPECT_NEAR(m.origin().y(), -0.125, 1e-12);
  EXPECT_FLOAT_EQ(m.elevation()(0, 0), -1.0f);
  EXPECT_FLOAT_EQ(m.elevation()(0, 5), 2.0f);
  EXPECT_NEAR(m.elevation()(3, 0), -1.0f + 3.0f * 51 / 255, 1e-6);
  EXPECT_NEAR(m.elevation()(2, 1), -1.0f + 3.0f * 102 / 255, 1e-6);

  // 16 bit: 65535 is white.
  cv::Mat deep(3, 3, CV_16UC1, cv::Scalar(0));
  deep.at<std::uint16_t>(1, 2) = 65535;
  deep.at<std::uint16_t>(2, 0) = 16384;
  ASSERT_TRUE(cv::imwrite(P("deep.png"), deep));
  r = RunStride("map from-image " + P("deep.png") + " --min-height 0 --max-height 1 --out " +
                P("deep.npz"));
  ASSERT_EQ(r.code, 0) << r.output;
  m = stride::terrain::LoadHeightMap(P("deep.npz"));
  EXPECT_DOUBLE_EQ(m.resolution(), 0.04);  // the default
  EXPECT_FLOAT_EQ(m.elevation()(1, 2), 1.0f);
  EXPECT_NEAR(m.elevation()(2, 0), 16384.0 / 65535, 1e-6);

  // Colour with alpha: grey from the colour, alpha 0 (and below half) unknown.
  cv::Mat bgra(2, 3, CV_8UC4, cv::Scalar(255, 255, 255, 255));
  bgra.at<cv::Vec4b>(0, 1) = {0, 0, 0, 0};          // black but transparent
  bgra.at<cv::Vec4b>(1, 1) = {0, 0, 255, 255};      // pure red
  bgra.at<cv::Vec4b>(1, 2) = {255, 255, 255, 100};  // alpha 100 of 255: unknown
  bgra.at<cv::Vec4b>(0, 2) = {0, 0, 0, 200};        // alpha 200: known, black
  ASSERT_TRUE(cv::imwrite(P("alpha.png"), bgra));
  r = RunStride("map from-image " + P("alpha.png") + " --min-height 0 --max-height 1 --out " +
                P("alpha.npz"));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("2 unknown cells"), std::string::npos) << r.output;
  m = stride::terrain::LoadHeightMap(P("alpha.npz"));
  EXPECT_TRUE(std::isnan(m.elevation()(0, 1)));
  EXPECT_TRUE(std::isnan(m.elevation()(1, 2)));
  EXPECT_FLOAT_EQ(m.elevation()(0, 0), 1.0f);
  EXPECT_FLOAT_EQ(m.elevation()(0, 2), 0.0f);
  EXPECT_NEAR(m.elevation()(1, 1), 0.299, 2e-3);  // OpenCV's grey of red

  // Colour without alpha: converted to grey, nothing unknown.
  cv::Mat bgr(2, 2, CV_8UC3, cv::Scalar(0, 255, 0));
  ASSERT_TRUE(cv::imwrite(P("green.png"), bgr));
  r = RunStride("map from-image " + P("green.png") + " --min-height 0 --max-height 1 --out " +
                P("green.npz"));
  ASSERT_EQ(r.code, 0) << r.output;
  m = stride::terrain::LoadHeightMap(P("green.npz"));
  EXPECT_NEAR(m.elevation()(1, 1), 0.587, 2e-3);
}

TEST_F(Cli, MapFromImageBadInputIsExitTwoNamingTheProblem) {
  cv::Mat grey(4, 4, CV_8UC1, cv::Scalar(10));
  ASSERT_TRUE(cv::imwrite(P("g.png"), grey));
  const std::string out = " --out " + P("m.npz");
  Result r =
      RunStride("map from-image " + P("missing.png") + " --min-height 0 --max-height 1" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("missing.png: cannot read: no such file"), std::string::npos) << r.output;
  r = RunStride("map from-image " + dir_.string() + " --min-height 0 --max-height 1" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("is a directory"), std::string::npos) << r.output;
  for (const char* range : {"--min-height 1 --max-height 1", "--min-height 2 --max-height 1",
                            "--min-height nan --max-height 1"}) {
    r = RunStride("map from-image " + P("g.png") + " " + range + out);
    EXPECT_EQ(r.code, 2) << range;
    EXPECT_NE(r.output.find("--min-height"), std::string::npos) << range << ": " << r.output;
  }
  r = RunStride("map from-image " + P("g.png") + " --max-height 1" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--min-height is required"), std::string::npos) << r.output;
  for (const char* res : {"0", "-0.04", "nan"}) {
    r = RunStride("map from-image " + P("g.png") + " --resolution " + res +
                  " --min-height 0 --max-height 1" + out);
    EXPECT_EQ(r.code, 2) << res;
    EXPECT_NE(r.output.find("--resolution"), std::string::npos) << res << ": " << r.output;
  }
  std::ofstream(P("empty.png")).close();  // an empty file
  std::ofstream(P("text.png")) << "not an image";
  for (const char* file : {"empty.png", "text.png"}) {
    r = RunStride("map from-image " + P(file) + " --min-height 0 --max-height 1" + out);
    EXPECT_EQ(r.code, 2) << file;
    EXPECT_NE(r.output.find(std::string(file) + ": cannot read as an image"), std::string::npos)
        << r.output;
  }
  EXPECT_FALSE(fs::exists(P("m.npz")));
}

// The 20 m map a user tried: grid_map_demos/data/terrain.png of ANYbotics'
// grid_map (BSD-3-Clause; 500 x 500 RGBA pixels; its filters demo reads it at
// 2 cm from -0.5 m to 1.0 m), here at 4 cm: the fixture in
// tests/fixtures/grid_map (its README says where it came from), or the
// terrain.png of the folder STRIDE_REAL_MAPS names.
TEST_F(Cli, RealElevationImageImportsAndPlans) {
  const char* dir = std::getenv("STRIDE_REAL_MAPS");
  const std::string image =
      std::string(dir != nullptr ? dir : STRIDE_SOURCE_DIR "/tests/fixtures/grid_map") +
      "/terrain.png";
  ASSERT_TRUE(fs::exists(image)) << image;
  Result r = RunStride("map from-image " + image +
                       " --resolution 0.04 --min-height -0.5 --max-height 1.0 --out " +
                       P("terrain.npz") + " --json");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("\"rows\":500"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"cols\":500"), std::string::npos) << r.output;
  r = RunStride("bench plan --map " + P("terrain.npz") +
                " --queries 3 --no-shortest --json --weights " STRIDE_SOURCE_DIR
                "/weights/motion_cost.safetensors --robot " STRIDE_SOURCE_DIR
                "/configs/robots/anymal_c.yaml --config " STRIDE_SOURCE_DIR
                "/configs/planner.yaml");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("\"queries\":3"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"size\":[20.0,20.0]"), std::string::npos) << r.output;
}

}  // namespace
