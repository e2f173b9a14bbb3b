// Point-cloud files (mapping/point_cloud.h): .pcd as PCL writes it (ascii and
// binary, extra fields, COUNT > 1, organised clouds with NaN), .npy N x 3, and
// a clear InputError for every malformed input.

#include "stride/mapping/point_cloud.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "stride/core/random.h"
#include "stride/terrain/npz.h"
#include "test_util.h"

namespace stride::mapping {
namespace {

namespace fs = std::filesystem;
using stride::testing::ErrorOf;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

std::vector<std::uint8_t> Bytes(const std::string& s) { return {s.begin(), s.end()}; }

PointCloud Pcd(const std::vector<std::uint8_t>& b, CloudFileStats* stats = nullptr) {
  return DecodePcd(b.data(), b.size(), "test.pcd", stats);
}
PointCloud Pcd(const std::string& s, CloudFileStats* stats = nullptr) {
  return Pcd(Bytes(s), stats);
}
std::string PcdError(const std::string& s) {
  return ErrorOf([&] { Pcd(s); });
}

std::string Header(const std::string& fields, const std::string& sizes, const std::string& types,
                   const std::string& counts, std::size_t width, std::size_t height,
                   const std::string& data) {
  return "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " + fields + "\nSIZE " +
         sizes + "\nTYPE " + types + "\nCOUNT " + counts + "\nWIDTH " + std::to_string(width) +
         "\nHEIGHT " + std::to_string(height) + "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
         std::to_string(width * height) + "\nDATA " + data + "\n";
}

template <typename T>
void Append(std::vector<std::uint8_t>* out, T v) {
  std::uint8_t b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // the test machine is little-endian, as PCL files are
  out->insert(out->end(), b, b + sizeof(T));
}

std::vector<Eigen::Vector3f> RandomPoints(int n, std::uint64_t seed) {
  RandomStream rng(seed);
  std::vector<Eigen::Vector3f> p;
  for (int k = 0; k < n; ++k)
    p.emplace_back(static_cast<float>(rng.Uniform(-50, 50)),
                   static_cast<float>(rng.Uniform(-50, 50)),
                   static_cast<float>(rng.Uniform(-3, 3)));
  return p;
}

class CloudFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stride_cloud_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }
  void Write(const std::string& path, const std::vector<std::uint8_t>& bytes) const {
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()),
               static_cast<std::streamsize>(bytes.size()));
  }
  fs::path dir_;
};

TEST_F(CloudFiles, AsciiPcdRoundTripIsExact) {
  const auto points = RandomPoints(500, 1);
  std::string text = Header("x y z", "4 4 4", "F F F", "1 1 1", points.size(), 1, "ascii");
  char line[128];
  for (const auto& p : points) {
    // 9 significant digits print a float so that it reads back exactly.
    std::snprintf(line, sizeof(line), "%.9g %.9g %.9g\n", p.x(), p.y(), p.z());
    text += line;
  }
  Write(P("a.pcd"), Bytes(text));
  CloudFileStats stats;
  const PointCloud cloud = LoadPointCloud(P("a.pcd"), &stats);
  ASSERT_EQ(cloud.size(), points.size());
  for (std::size_t k = 0; k < points.size(); ++k) EXPECT_EQ(cloud.points[k], points[k]) << k;
  EXPECT_EQ(stats.points_in_file, points.size());
  EXPECT_EQ(stats.non_finite, 0u);
}

TEST_F(CloudFiles, BinaryPcdRoundTripIsExact) {
  const auto points = RandomPoints(700, 2);
  std::vector<std::uint8_t> b =
      Bytes(Header("x y z", "4 4 4", "F F F", "1 1 1", points.size(), 1, "binary"));
  for (const auto& p : points) Append(&b, p.x()), Append(&b, p.y()), Append(&b, p.z());
  Write(P("b.PCD"), b);  // the extension in any case
  const PointCloud cloud = LoadPointCloud(P("b.PCD"));
  ASSERT_EQ(cloud.size(), points.size());
  for (std::size_t k = 0; k < points.size(); ++k) EXPECT_EQ(cloud.points[k], points[k]) << k;
}

TEST(Pcd, Float64CoordinatesAsciiAndBinary) {
  std::vector<std::uint8_t> b = Bytes(Header("x y z", "8 8 8", "F F F", "1 1 1", 2, 1, "binary"));
  for (double v : {1.25, -2.5, 3.0, 1e-3, 7.0, -1e4}) Append(&b, v);
  PointCloud c = Pcd(b);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.points[0], Eigen::Vector3f(1.25f, -2.5f, 3.0f));
  EXPECT_EQ(c.points[1], Eigen::Vector3f(1e-3f, 7.0f, -1e4f));
  c = Pcd(Header("x y z", "8 4 8", "F F F", "1 1 1", 1, 1, "ascii") + "0.1 +2 -3e1\n");
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c.points[0], Eigen::Vector3f(0.1f, 2.0f, -30.0f));
}

// Fields before, between and after x, y, z, of every type, with COUNT > 1 and
// PCL's '_' padding: only x, y, z come out, from the right bytes.
TEST(Pcd, ExtraFieldsAndCountsAreSkipped) {
  const std::string fields = "intensity x _ y normal z rgb descriptor";
  const std::string sizes = "4 4 1 8 4 4 4 2";
  const std::string types = "F F U F F F U I";
  const std::string counts = "1 1 3 1 3 1 1 5";
  std::vector<std::uint8_t> b = Bytes(Header(fields, sizes, types, counts, 2, 1, "binary"));
  std::string ascii = Header(fields, sizes, types, counts, 2, 1, "ascii");
  for (int k = 0; k < 2; ++k) {
    const float x = 1.5f + k, z = -0.25f * (k + 1);
    const double y = 10.0 + k;
    Append(&b, 99.0f);  // intensity
    Append(&b, x);
    for (int pad = 0; pad < 3; ++pad) Append(&b, std::uint8_t{0xAB});
    Append(&b, y);
    for (int n = 0; n < 3; ++n) Append(&b, 0.5f);  // normal
    Append(&b, z);
    Append(&b, std::uint32_t{0xFF8000});  // rgb
    for (int d = 0; d < 5; ++d) Append(&b, std::int16_t(-d));
    ascii += "99 " + std::to_string(x) + " 171 171 171 " + std::to_string(y) + " 0.5 0.5 0.5 " +
             std::to_string(z) + " 16744448 0 -1 -2 -3 -4\n";
  }
  for (const PointCloud& c : {Pcd(b), Pcd(ascii)}) {
    ASSERT_EQ(c.size(), 2u);
    EXPECT_EQ(c.points[0], Eigen::Vector3f(1.5f, 10.0f, -0.25f));
    EXPECT_EQ(c.points[1], Eigen::Vector3f(2.5f, 11.0f, -0.5f));
  }
}

TEST(Pcd, OldHeadersWithoutOptionalLinesAndCrlf) {
  // No VERSION, COUNT, HEIGHT, VIEWPOINT or POINTS: PCL's defaults.
  PointCloud c = Pcd(
      "FIELDS x y z\r\nSIZE 4 4 4\r\nTYPE F F F\r\nWIDTH 2\r\nDATA ascii\r\n1 2 3\r\n\r\n4 5 6");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.points[1], Eigen::Vector3f(4, 5, 6));
  // COLUMNS, PCL's name for FIELDS before 0.7.
  c =
      Pcd("VERSION .5\nCOLUMNS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT "
          "1\nPOINTS 1\nDATA ascii\n7 8 9\n");
  EXPECT_EQ(c.points[0], Eigen::Vector3f(7, 8, 9));
}

TEST(Pcd, NonFinitePointsOfAnOrganisedCloudAreDropped) {
  std::vector<std::uint8_t> b = Bytes(Header("x y z", "4 4 4", "F F F", "1 1 1", 3, 2, "binary"));
  const float inf = std::numeric_limits<float>::infinity();
  const float v[6][3] = {{1, 2, 3},    {kNaN, kNaN, kNaN}, {4, 5, 6},
                         {1, kNaN, 1}, {inf, 0, 0},        {7, 8, 9}};
  for (const auto& p : v) Append(&b, p[0]), Append(&b, p[1]), Append(&b, p[2]);
  CloudFileStats stats;
  PointCloud c = Pcd(b, &stats);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.points[2], Eigen::Vector3f(7, 8, 9));
  EXPECT_EQ(stats.points_in_file, 6u);
  EXPECT_EQ(stats.non_finite, 3u);
  // ascii: PCL writes "nan".
  c = Pcd(
      Header("x y z", "4 4 4", "F F F", "1 1 1", 3, 1, "ascii") + "nan nan nan\n1 2 3\n-inf 0 0\n",
      &stats);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(stats.non_finite, 2u);
}

// Each malformed input: an InputError naming the file and what is wrong.
TEST(Pcd, MalformedInputsNameTheFileAndTheField) {
  const std::string xyz = Header("x y z", "4 4 4", "F F F", "1 1 1", 3, 1, "ascii");
  const std::string three = xyz + "1 2 3\n4 5 6\n7 8 9\n";
  std::vector<std::uint8_t> binary =
      Bytes(Header("x y z", "4 4 4", "F F F", "1 1 1", 3, 1, "binary"));
  for (int k = 0; k < 9; ++k) Append(&binary, float(k));
  ASSERT_EQ(Pcd(three).size(), 3u);
  ASSERT_EQ(Pcd(binary).size(), 3u);

  std::vector<std::uint8_t> truncated(binary.begin(), binary.end() - 1);
  std::vector<std::uint8_t> longer = binary;
  longer.push_back(0);
  struct Case {
    std::string name, input, expected;
  };
  const std::vector<Case> cases = {
      {"truncated binary", std::string(truncated.begin(), truncated.end()),
       "DATA binary holds 35 bytes; POINTS 3 of 12-byte records need 36 (truncated)"},
      {"binary with extra bytes", std::string(longer.begin(), longer.end()),
       "(extra bytes at the end)"},
      {"truncated ascii", xyz + "1.25 2.25 3.25\n4.25 5.25 6.25\n",
       "DATA ascii ends after 2 of POINTS 3 points (truncated)"},
      {"ascii with more points", three + "1 1 1\n",
       "line 15: DATA ascii holds more than POINTS 3 points"},
      {"ascii short line", xyz + "1 2 3\n4.25 5.25\n7 8 9\n",
       "line 13 (point 1): 2 values, but FIELDS and COUNT give 3"},
      {"ascii not a number", xyz + "1 2 3\n4 five 6\n7 8 9\n", "value 1 is 'five', not a number"},
      {"POINTS vs WIDTH x HEIGHT",
       "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 5\nDATA ascii\n",
       "POINTS 5 disagrees with WIDTH x HEIGHT (2 x 2 = 4)"},
      {"no z", Header("x y intensity", "4 4 4", "F F F", "1 1 1", 1, 1, "ascii") + "1 2 3\n",
       "FIELDS has no 'z'"},
      {"unknown TYPE", Header("x y z rgb", "4 4 4 4", "F F F Q", "1 1 1 1", 1, 1, "ascii"),
       "TYPE of field 'rgb' is 'Q' (expected I, U or F)"},
      {"unknown SIZE", Header("x y z rgb", "4 4 4 3", "F F F U", "1 1 1 1", 1, 1, "ascii"),
       "SIZE of field 'rgb' is 3; TYPE U takes 1, 2, 4 or 8"},
      {"float16 coordinate", Header("x y z", "2 4 4", "F F F", "1 1 1", 1, 1, "ascii"),
       "SIZE of field 'x' is 2; TYPE F takes 4 or 8"},
      {"integer coordinate", Header("x y z", "4 4 4", "F I F", "1 1 1", 1, 1, "ascii"),
       "field 'y' has TYPE I; coordinates must be F"},
      {"coordinate with COUNT 2", Header("x y z", "4 4 4", "F F F", "1 1 2", 1, 1, "ascii"),
       "field 'z' has COUNT 2"},
      {"COUNT 0", Header("x y z n", "4 4 4 4", "F F F F", "1 1 1 0", 1, 1, "ascii"),
       "COUNT of field 'n' is '0'"},
      {"record too large", Header("x y z d", "4 4 4 8", "F F F F", "1 1 1 200000", 1, 1, "binary"),
       "one point takes more than 1048576 bytes"},
      {"binary_compressed", Header("x y z", "4 4 4", "F F F", "1 1 1", 1, 1, "binary_compressed"),
       "DATA binary_compressed (LZF) is not supported"},
      {"unknown DATA", Header("x y z", "4 4 4", "F F F", "1 1 1", 1, 1, "hex"),
       "DATA: expected ascii, binary or binary_compressed, got 'hex'"},
      {"no DATA line", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\n",
       "the header has no DATA line"},
      {"unknown keyword", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nCOLOUR red\nDATA ascii\n",
       "header line 5: unknown keyword 'COLOUR'"},
      {"SIZE length", "FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n",
       "SIZE has 2 values but FIELDS names 3"},
      {"no WIDTH", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nDATA ascii\n", "no WIDTH line"},
      {"bad WIDTH", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH -3\nDATA ascii\n",
       "WIDTH: expected one non-negative integer"},
      {"field twice", Header("x y z x", "4 4 4 4", "F F F F", "1 1 1 1", 1, 1, "ascii"),
       "FIELDS names 'x' twice"},
      {"keyword twice", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nWIDTH 1\nDATA ascii\n",
       "WIDTH appears twice"},
      {"WIDTH x HEIGHT overflows",
       "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 18446744073709551615\nHEIGHT 2\nDATA binary\n",
       "WIDTH x HEIGHT (18446744073709551615 x 2) overflows"},
      {"absurd POINTS", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4000000000\nDATA binary\n",
       "POINTS 4000000000 is more than the 100000000 points"},
      {"big POINTS, few bytes (binary)",
       "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 90000000\nDATA binary\n1234",
       "DATA binary holds 4 bytes; POINTS 90000000 of 12-byte records need 1080000000 (truncated)"},
      {"big POINTS, few bytes (ascii)",
       "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 90000000\nDATA ascii\n1 2 3\n",
       "DATA ascii holds 6 bytes, too few for POINTS 90000000"},
      {"no point", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 0\nDATA ascii\n",
       "the cloud holds no point"},
      {"no finite point", xyz + "nan 1 1\n1 nan 1\n1 1 inf\n",
       "no finite point: all 3 points have a NaN or infinite coordinate"},
      {"beyond float32", Header("x y z", "8 8 8", "F F F", "1 1 1", 1, 1, "ascii") + "1e300 0 0\n",
       "point 0: x = 1e+300 is beyond the float32 range"},
      {"VIEWPOINT", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nVIEWPOINT 0 0 0\nDATA ascii\n",
       "VIEWPOINT: expected 7 numbers"},
      {"binary junk", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16),
       "unknown keyword '\\x89PNG'"},
      {"empty", "", "not a .pcd file: the header has no DATA line"},
  };
  for (const Case& c : cases) {
    const std::string message = PcdError(c.input);
    EXPECT_NE(message.find("test.pcd: "), std::string::npos) << c.name << ": " << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << c.name << ": " << message;
  }
}

TEST_F(CloudFiles, NpyFloat32AndFloat64) {
  const auto points = RandomPoints(100, 3);
  PointCloud cloud;
  cloud.points = points;
  cloud.points[7].y() = kNaN;  // dropped
  SavePointCloudNpy(cloud, P("a.npy"));
  CloudFileStats stats;
  PointCloud back = LoadPointCloud(P("a.npy"), &stats);
  ASSERT_EQ(back.size(), 99u);
  EXPECT_EQ(stats.points_in_file, 100u);
  EXPECT_EQ(stats.non_finite, 1u);
  EXPECT_EQ(back.points[7], points[8]);

  std::vector<double> xyz;
  for (const auto& p : points) xyz.insert(xyz.end(), {p.x(), p.y(), double(p.z()) + 1e-12});
  terrain::WriteNpy(P("b.npy"), terrain::NpyArray::From(terrain::DType::kFloat64,
                                                        {points.size(), 3}, xyz.data()));
  back = LoadPointCloud(P("b.npy"));
  ASSERT_EQ(back.size(), points.size());
  for (std::size_t k = 0; k < points.size(); ++k) EXPECT_EQ(back.points[k], points[k]);
}

TEST(Npy, WrongShapesAndTypesAreRefused) {
  const auto error = [](terrain::DType dtype, std::vector<std::size_t> shape) {
    std::size_t n = 1;
    for (auto s : shape) n *= s;
    terrain::NpyArray a;
    a.dtype = dtype;
    a.shape = shape;
    a.bytes.assign(n * terrain::ItemSize(dtype), 0);
    const auto bytes = terrain::EncodeNpy(a);
    return ErrorOf([&] { DecodeNpyCloud(bytes.data(), bytes.size(), "p.npy"); });
  };
  EXPECT_NE(error(terrain::DType::kFloat32, {4, 2})
                .find("p.npy: points must have shape (N, 3) (x, y, z per row), got (4, 2)"),
            std::string::npos);
  EXPECT_NE(error(terrain::DType::kFloat32, {4, 3, 1}).find("got (4, 3, 1)"), std::string::npos);
  EXPECT_NE(error(terrain::DType::kFloat64, {3}).find("got (3,)"), std::string::npos);
  EXPECT_NE(error(terrain::DType::kInt32, {4, 3})
                .find("p.npy: points must be float32 or float64, got int32"),
            std::string::npos);
  EXPECT_NE(error(terrain::DType::kFloat32, {0, 3}).find("p.npy: the cloud holds no point"),
            std::string::npos);
  const std::string junk = "\x93NUMPY garbage";
  EXPECT_NE(ErrorOf([&] {
              DecodeNpyCloud(reinterpret_cast<const std::uint8_t*>(junk.data()), junk.size(),
                             "p.npy");
            }).find("p.npy"),
            std::string::npos);
  // error() itself must be able to succeed: a well-formed array decodes.
  const float one[3] = {1, 2, 3};
  const auto ok =
      terrain::EncodeNpy(terrain::NpyArray::From(terrain::DType::kFloat32, {1, 3}, one));
  EXPECT_EQ(DecodeNpyCloud(ok.data(), ok.size(), "p.npy").size(), 1u);
}

TEST_F(CloudFiles, LoadRefusesUnknownExtensionsAndMissingFiles) {
  Write(P("c.txt"), Bytes("1 2 3\n"));
  EXPECT_NE(ErrorOf([&] {
              LoadPointCloud(P("c.txt"));
            }).find("unknown point-cloud file type '.txt' (expected .npy or .pcd)"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { LoadPointCloud(P("none.pcd")); }).find("none.pcd: cannot read file"),
            std::string::npos);
  fs::create_directories(P("dir.pcd"));
  EXPECT_NE(ErrorOf([&] { LoadPointCloud(P("dir.pcd")); }).find("is a directory"),
            std::string::npos);
  Write(P("bad.pcd"), Bytes("FIELDS x y\n"));
  EXPECT_NE(ErrorOf([&] { LoadPointCloud(P("bad.pcd")); }).find(P("bad.pcd") + ": "),
            std::string::npos);
}

// Real files from the Point Cloud Library's test data (BSD-3-Clause):
// test/lamppost.pcd (an outdoor lamp post, 1771 points, DATA ascii) and
// test/office1_keypoints.pcd (an office scan's keypoints, 1318 points, x y z
// intensity, DATA binary); counts and bounding boxes as numpy reads them.
// The fixtures in tests/fixtures/pcl (its README says where they came
// from), or the files of the folder STRIDE_REAL_CLOUDS names.
std::string RealCloud(const char* file) {
  const char* dir = std::getenv("STRIDE_REAL_CLOUDS");
  return std::string(dir != nullptr ? dir : STRIDE_SOURCE_DIR "/tests/fixtures/pcl") + "/" + file;
}

TEST(RealPcd, LamppostAsciiAndOfficeKeypointsBinary) {
  struct Fixture {
    const char* file;
    std::size_t points;
    Eigen::Vector3f lo, hi;
  };
  const Fixture fixtures[] = {
      {"lamppost.pcd",
       1771,
       {-11.171875f, -0.375f, -5.447998f},
       {-9.765625f, 0.59375f, 0.46699905f}},
      {"office1_keypoints.pcd",
       1318,
       {-10.987968f, -8.7699995f, -1.3615f},
       {10.130501f, 5.908334f, 2.1778333f}},
  };
  for (const Fixture& f : fixtures) {
    CloudFileStats stats;
    const PointCloud c = LoadPointCloud(RealCloud(f.file), &stats);
    ASSERT_EQ(c.size(), f.points) << f.file;
    EXPECT_EQ(stats.non_finite, 0u);
    Eigen::Vector3f lo = c.points[0], hi = c.points[0];
    for (const auto& p : c.points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    EXPECT_TRUE(lo.isApprox(f.lo, 1e-6f)) << f.file << ": " << lo.transpose();
    EXPECT_TRUE(hi.isApprox(f.hi, 1e-6f)) << f.file << ": " << hi.transpose();
  }
}

}  // namespace
}  // namespace stride::mapping
