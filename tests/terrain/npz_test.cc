#include "stride/terrain/npz.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>

#include "stride/core/error.h"
#include "stride/terrain/map_io.h"
#include "test_util.h"

namespace stride::terrain {
namespace {

namespace fs = std::filesystem;

class NpzTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stride_npz_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  static std::string Bytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static void Write(const std::string& path, const std::string& bytes) {
    std::ofstream(path, std::ios::binary) << bytes;
  }
  fs::path dir_;
};

HeightMap SampleMap() {
  HeightMap m(5, 7, 0.04, {-1.5, 2.25});
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 7; ++j) m.elevation()(i, j) = 0.1f * i - 0.01f * j;
  m.elevation()(2, 3) = std::numeric_limits<float>::quiet_NaN();
  auto& s = m.AddLayer("steppable", 1.0f);
  s(0, 0) = 0.0f;
  return m;
}

TEST_F(NpzTest, ArraysOfEveryDTypeRoundTrip) {
  NpzArrays arrays;
  const float f[6] = {1.5f, -2, 3, 4, 5, std::numeric_limits<float>::quiet_NaN()};
  const double d = 0.04;
  const std::uint8_t u8[3] = {0, 1, 255};
  const std::uint64_t u64[2] = {1ULL << 40, 7};
  const std::int32_t i32[2] = {-5, 6};
  arrays["f"] = NpyArray::From(DType::kFloat32, {2, 3}, f);
  arrays["scalar"] = NpyArray::From(DType::kFloat64, {}, &d);
  arrays["u8"] = NpyArray::From(DType::kUInt8, {3}, u8);
  arrays["u64"] = NpyArray::From(DType::kUInt64, {2, 1}, u64);
  arrays["i32"] = NpyArray::From(DType::kInt32, {2}, i32);
  WriteNpz(Path("a.npz"), arrays);
  const NpzArrays back = ReadNpz(Path("a.npz"));
  ASSERT_EQ(back.size(), arrays.size());
  for (const auto& [name, a] : arrays) {
    ASSERT_TRUE(back.count(name)) << name;
    EXPECT_EQ(back.at(name).dtype, a.dtype) << name;
    EXPECT_EQ(back.at(name).shape, a.shape) << name;
    EXPECT_EQ(back.at(name).bytes, a.bytes) << name;
  }
  EXPECT_EQ(back.at("u64").ToDoubles()[0], static_cast<double>(1ULL << 40));
  EXPECT_FALSE(fs::exists(Path("a.npz.tmp")));
}

TEST_F(NpzTest, SameArraysGiveSameBytes) {
  SaveHeightMap(SampleMap(), Path("a.npz"));
  SaveHeightMap(SampleMap(), Path("b.npz"));
  EXPECT_EQ(Bytes(Path("a.npz")), Bytes(Path("b.npz")));
}

TEST_F(NpzTest, MapRoundTripKeepsEverything) {
  const HeightMap m = SampleMap();
  SaveHeightMap(m, Path("m.npz"));
  const HeightMap r = LoadHeightMap(Path("m.npz"));
  EXPECT_EQ(r.rows(), 5);
  EXPECT_EQ(r.cols(), 7);
  EXPECT_EQ(r.resolution(), 0.04);
  EXPECT_EQ(r.origin(), m.origin());
  EXPECT_TRUE(std::isnan(r.elevation()(2, 3)));
  EXPECT_EQ(r.elevation()(4, 6), m.elevation()(4, 6));
  EXPECT_EQ(r.layer("steppable")(0, 0), 0.0f);
  EXPECT_EQ(r.layer("steppable")(1, 0), 1.0f);
}

TEST_F(NpzTest, NpyRoundTripAndHeaderIsNumpyShaped) {
  const float f[4] = {1, 2, 3, 4};
  WriteNpy(Path("e.npy"), NpyArray::From(DType::kFloat32, {2, 2}, f));
  const std::string bytes = Bytes(Path("e.npy"));
  EXPECT_EQ(bytes.substr(1, 5), "NUMPY");
  EXPECT_EQ((bytes.size() - 4 * 4) % 64, 0u);  // header padded to 64 bytes
  EXPECT_NE(bytes.find("'shape': (2, 2)"), std::string::npos);
  const NpyArray back = ReadNpy(Path("e.npy"));
  EXPECT_EQ(back.ToFloats(), std::vector<float>(f, f + 4));
  const double one = 1;
  WriteNpy(Path("v.npy"), NpyArray::From(DType::kFloat64, {1}, &one));
  EXPECT_NE(Bytes(Path("v.npy")).find("'shape': (1,)"), std::string::npos);
}

TEST_F(NpzTest, BadFilesAreClearInputErrors) {
  EXPECT_NE(
      stride::testing::ErrorOf([&] { LoadHeightMap(Path("missing.npz")); }).find("cannot read"),
      std::string::npos);
  Write(Path("text.npz"), "this is not a zip file");
  EXPECT_NE(stride::testing::ErrorOf([&] {
              LoadHeightMap(Path("text.npz"));
            }).find("not a readable .npz"),
            std::string::npos);
  SaveHeightMap(SampleMap(), Path("good.npz"));
  const std::string good = Bytes(Path("good.npz"));
  Write(Path("truncated.npz"), good.substr(0, good.size() / 2));
  EXPECT_THROW(LoadHeightMap(Path("truncated.npz")), InputError);
  Write(Path("bad.npy"), "\x93NUMPY\x01\x00\x10\x00{'descr': '<f4'}");
  EXPECT_THROW(ReadNpy(Path("bad.npy")), InputError);
  const float f[2] = {1, 2};
  NpyArray big_endian = NpyArray::From(DType::kFloat32, {2}, f);
  std::vector<std::uint8_t> enc = EncodeNpy(big_endian);
  std::string s(enc.begin(), enc.end());
  s.replace(s.find("<f4"), 3, ">f4");
  EXPECT_NE(stride::testing::ErrorOf([&] {
              DecodeNpy(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), "x");
            }).find("unsupported dtype"),
            std::string::npos);
  // Data shorter than the shape says.
  EXPECT_NE(
      stride::testing::ErrorOf([&] { DecodeNpy(enc.data(), enc.size() - 1, "x"); }).find("needs 8"),
      std::string::npos);
}

TEST_F(NpzTest, MapFilesMissingOrMalformedFieldsNameTheField) {
  const float e[4] = {0, 0, 0, 0};
  const double res = 0.04, neg = -1.0;
  const double origin[2] = {0, 0};
  const auto base = [&] {
    NpzArrays a;
    a["elevation"] = NpyArray::From(DType::kFloat32, {2, 2}, e);
    a["resolution"] = NpyArray::From(DType::kFloat64, {}, &res);
    a["origin"] = NpyArray::From(DType::kFloat64, {2}, origin);
    return a;
  };
  auto a = base();
  a.erase("resolution");
  WriteNpz(Path("nores.npz"), a);
  EXPECT_NE(
      stride::testing::ErrorOf([&] { LoadHeightMap(Path("nores.npz")); }).find("no 'resolution'"),
      std::string::npos);
  a = base();
  a["resolution"] = NpyArray::From(DType::kFloat64, {}, &neg);
  WriteNpz(Path("negres.npz"), a);
  EXPECT_NE(stride::testing::ErrorOf([&] {
              LoadHeightMap(Path("negres.npz"));
            }).find("'resolution' must be"),
            std::string::npos);
  a = base();
  a["elevation"] = NpyArray::From(DType::kFloat32, {4}, e);
  WriteNpz(Path("flat.npz"), a);
  EXPECT_NE(stride::testing::ErrorOf([&] { LoadHeightMap(Path("flat.npz")); }).find("2-D"),
            std::string::npos);
  a = base();
  a["steppable"] = NpyArray::From(DType::kFloat32, {4, 1}, e);
  WriteNpz(Path("layer.npz"), a);
  EXPECT_NE(
      stride::testing::ErrorOf([&] { LoadHeightMap(Path("layer.npz")); }).find("layer 'steppable'"),
      std::string::npos);
  // Issue 16: an infinite height is bad input, not unknown.
  const float inf[4] = {0, 0, std::numeric_limits<float>::infinity(), 0};
  a = base();
  a["elevation"] = NpyArray::From(DType::kFloat32, {2, 2}, inf);
  WriteNpz(Path("inf.npz"), a);
  EXPECT_NE(stride::testing::ErrorOf([&] {
              LoadHeightMap(Path("inf.npz"));
            }).find("'elevation' cell (1, 0) is inf"),
            std::string::npos);
  a = base();
  a["origin"] = NpyArray::From(DType::kFloat64, {1}, origin);
  WriteNpz(Path("origin.npz"), a);
  EXPECT_NE(stride::testing::ErrorOf([&] { LoadHeightMap(Path("origin.npz")); }).find("'origin'"),
            std::string::npos);
}

TEST_F(NpzTest, UnwritablePathIsAnInputErrorAndLeavesNothing) {
  EXPECT_NE(stride::testing::ErrorOf([&] {
              SaveHeightMap(SampleMap(), Path("no/such/dir/m.npz"));
            }).find("cannot write"),
            std::string::npos);
  const float f[1] = {1};
  EXPECT_THROW(WriteNpy(Path("no/such/dir/m.npy"), NpyArray::From(DType::kFloat32, {1}, f)),
               InputError);
}

}  // namespace
}  // namespace stride::terrain
