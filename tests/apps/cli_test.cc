// The `stride` program as a user meets it: --help, --version, exit codes
// (0 success, 2 bad input, 1 internal failure) and clear messages.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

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
  for (const char* sub : {"terrain", "map", "map info"}) {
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
  EXPECT_NE(r.output.find("--difficulty"), std::string::npos) << r.output;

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

}  // namespace
