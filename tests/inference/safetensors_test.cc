#include "stride/inference/safetensors.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "stride/core/error.h"

namespace stride::inference {
namespace {

std::vector<std::uint8_t> Make(const std::string& header, std::size_t data_bytes,
                               std::uint64_t declared = 0) {
  std::vector<std::uint8_t> out(8 + header.size() + data_bytes, 0);
  const std::uint64_t n = declared != 0 ? declared : header.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<std::uint8_t>(n >> (8 * i));
  std::memcpy(out.data() + 8, header.data(), header.size());
  return out;
}

// Expects an InputError whose message contains `part`.
void ExpectError(const std::vector<std::uint8_t>& bytes, const std::string& part) {
  try {
    ParseSafetensors(bytes.data(), bytes.size(), "w.safetensors");
    FAIL() << "no error; expected one containing '" << part << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("w.safetensors"), std::string::npos) << e.what();
  }
}

TEST(SafetensorsTest, RoundTripsTensorsAndMetadata) {
  SafetensorsFile f;
  f.tensors["a"] = {"F32", {2, 3}, {1, 2, 3, 4, 5, 6}};
  f.tensors["b"] = {"F32", {}, {-7.5f}};
  f.tensors["empty"] = {"F32", {0, 4}, {}};
  f.metadata["k"] = "v";
  const auto bytes = EncodeSafetensors(f);
  const SafetensorsFile g = ParseSafetensors(bytes.data(), bytes.size(), "x");
  ASSERT_EQ(g.tensors.size(), 3u);
  EXPECT_EQ(g.tensors.at("a").shape, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(g.tensors.at("a").values, f.tensors["a"].values);
  EXPECT_EQ(g.tensors.at("b").values, std::vector<float>{-7.5f});
  EXPECT_EQ(g.tensors.at("empty").Count(), 0);
  EXPECT_EQ(g.metadata.at("k"), "v");
}

TEST(SafetensorsTest, ConvertsHalfAndBFloat16) {
  const std::string h =
      R"({"h":{"dtype":"F16","shape":[4],"data_offsets":[0,8]},"b":{"dtype":"BF16","shape":[2],"data_offsets":[8,12]}})";
  auto bytes = Make(h, 12);
  const std::uint16_t half[4] = {0x3c00, 0xc000, 0x0001, 0x7bff};  // 1, -2, 2^-24, 65504
  const std::uint16_t bf[2] = {0x3f80, 0xc0a0};                    // 1, -5
  std::uint8_t* d = bytes.data() + 8 + h.size();
  for (int i = 0; i < 4; ++i) d[2 * i] = half[i] & 0xff, d[2 * i + 1] = half[i] >> 8;
  for (int i = 0; i < 2; ++i) d[8 + 2 * i] = bf[i] & 0xff, d[8 + 2 * i + 1] = bf[i] >> 8;
  const SafetensorsFile f = ParseSafetensors(bytes.data(), bytes.size(), "x");
  EXPECT_EQ(f.tensors.at("h").values, (std::vector<float>{1.0f, -2.0f, 5.9604645e-8f, 65504.0f}));
  EXPECT_EQ(f.tensors.at("b").values, (std::vector<float>{1.0f, -5.0f}));
}

TEST(SafetensorsTest, ConvertsIntegerDtypes) {
  const std::string h =
      R"({"i":{"dtype":"I64","shape":[2],"data_offsets":[0,16]},"u":{"dtype":"U8","shape":[1],"data_offsets":[16,17]},"s":{"dtype":"I16","shape":[1],"data_offsets":[17,19]}})";
  auto bytes = Make(h, 19);
  std::uint8_t* d = bytes.data() + 8 + h.size();
  d[0] = 7;                                  // 7
  for (int i = 8; i < 16; ++i) d[i] = 0xff;  // -1
  d[16] = 200;                               // 200
  d[17] = 0x00, d[18] = 0x80;                // -32768
  const SafetensorsFile f = ParseSafetensors(bytes.data(), bytes.size(), "x");
  EXPECT_EQ(f.tensors.at("i").values, (std::vector<float>{7.0f, -1.0f}));
  EXPECT_EQ(f.tensors.at("u").values, std::vector<float>{200.0f});
  EXPECT_EQ(f.tensors.at("s").values, std::vector<float>{-32768.0f});
  EXPECT_EQ(f.tensors.at("i").dtype, "I64");
}

TEST(SafetensorsTest, RejectsTruncatedFiles) {
  ExpectError({1, 2, 3}, "truncated");
  const std::string h = R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})";
  auto bytes = Make(h, 8);
  bytes.resize(bytes.size() - 3);  // data cut short
  ExpectError(bytes, "outside the file");
}

TEST(SafetensorsTest, RejectsHeaderLengthPastTheEnd) {
  ExpectError(Make("{}", 0, 1000), "past the end");
  ExpectError(Make("{}", 0, ~std::uint64_t{0}), "header length");
  ExpectError(Make("{}", 0, 1), "header length");
}

TEST(SafetensorsTest, RejectsInvalidJson) {
  ExpectError(Make(R"({"a": )", 0), "not valid JSON");
  ExpectError(Make(R"([1, 2])", 0), "JSON object");
  ExpectError(Make(R"({"a":1}xx)", 0), "not valid JSON");
}

TEST(SafetensorsTest, RejectsDuplicateNames) {
  ExpectError(
      Make(
          R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},"a":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})",
          8),
      "duplicate key 'a'");
  ExpectError(Make(R"({"__metadata__":{"k":"1","k":"2"}})", 0), "duplicate key 'k'");
}

TEST(SafetensorsTest, RejectsBadDtypeShapeAndKeys) {
  ExpectError(Make(R"({"a":{"dtype":"Q4","shape":[1],"data_offsets":[0,8]}})", 8), "dtype");
  ExpectError(Make(R"({"a":{"dtype":7,"shape":[1],"data_offsets":[0,8]}})", 8), "dtype");
  ExpectError(Make(R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", 8),
              "needs 12 bytes");
  ExpectError(Make(R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,8]}})", 8),
              "non-negative");
  ExpectError(
      Make(R"({"a":{"dtype":"F32","shape":[4294967296,4294967296,16],"data_offsets":[0,8]}})", 8),
      "overflows");
  ExpectError(Make(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8],"x":1}})", 8),
              "unknown key 'x'");
  ExpectError(Make(R"({"a":{"dtype":"F32","shape":[2]}})", 8), "data_offsets");
  ExpectError(Make(R"({"__metadata__":{"k":1}})", 0), "must be a string");
}

TEST(SafetensorsTest, RejectsOverlappingGappedAndOutOfFileSpans) {
  ExpectError(
      Make(
          R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"b":{"dtype":"F32","shape":[2],"data_offsets":[4,12]}})",
          12),
      "overlaps");
  ExpectError(Make(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})", 8), "gap");
  ExpectError(Make(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[8,0]}})", 8), "begin > end");
  ExpectError(Make(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 4),
              "outside the file");
  ExpectError(Make(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", 8),
              "trailing bytes");
}

}  // namespace
}  // namespace stride::inference
