#include "stride/mapping/point_cloud.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string_view>

#include "stride/core/error.h"
#include "stride/terrain/npz.h"

namespace stride::mapping {
namespace {

// Bounds that keep every size computation far from overflow and every
// allocation backed by bytes that are there.
constexpr std::size_t kMaxFields = 4096;
constexpr std::uint64_t kMaxRecordBytes = 1 << 20;  // one binary point record
constexpr std::size_t kMaxHeaderBytes = 1 << 20;    // everything before the data

struct PcdField {
  std::string name;
  std::uint64_t size{0};
  char type{0};
  std::uint64_t count{1};
  std::uint64_t offset{0};  // bytes into a binary record
  std::uint64_t column{0};  // first value of the field in an ascii line
};

enum class PcdData { kAscii, kBinary };

struct PcdHeader {
  std::vector<PcdField> fields;
  std::uint64_t points{0};
  PcdData data{PcdData::kAscii};
  std::size_t data_offset{0};  // first byte after the DATA line
  int data_line{0};            // number of the DATA line (1-based)
  std::uint64_t record_bytes{0};
  std::uint64_t values_per_point{0};
  int xyz[3]{-1, -1, -1};  // field index of x, y, z
};

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Whitespace-separated tokens of one line; at most `limit` of them (the rest
// only counted in *total).
void Tokenize(std::string_view line, std::vector<std::string_view>* tokens, std::size_t limit,
              std::size_t* total) {
  tokens->clear();
  *total = 0;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    if (i == line.size()) break;
    const std::size_t begin = i;
    while (i < line.size() && !IsSpace(line[i])) ++i;
    if (tokens->size() < limit) tokens->push_back(line.substr(begin, i - begin));
    ++*total;
  }
}

bool ParseUnsigned(std::string_view s, std::uint64_t* v) {
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
  return ec == std::errc() && end == s.data() + s.size();
}

// A decimal number as PCL writes it ("1.5", "-2e-3", "nan", "inf"); a leading
// '+' is taken too. Out-of-range magnitudes are refused (from_chars).
bool ParseNumber(std::string_view s, double* v) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
  if (end != s.data() + s.size()) return false;
  if (ec == std::errc::result_out_of_range) {
    // A magnitude beyond double (or a subnormal): strtod gives +-inf or the
    // tiny value, as a C reader would; an infinite coordinate is then dropped.
    *v = std::strtod(std::string(s).c_str(), nullptr);
    return true;
  }
  return ec == std::errc();
}

// Quotes a token for a message, cut short and with unprintable bytes escaped
// (the token may be binary garbage).
std::string Quote(std::string_view s) {
  std::string out = "'";
  for (std::size_t i = 0; i < s.size() && i < 40; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (std::isprint(c)) {
      out += static_cast<char>(c);
    } else {
      static const char* kHex = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (s.size() > 40) out += "...";
  return out + "'";
}

std::uint32_t LoadU32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

double LoadFloat(const std::uint8_t* p, std::uint64_t size) {
  if (size == 4) return std::bit_cast<float>(LoadU32(p));
  const std::uint64_t bits =
      static_cast<std::uint64_t>(LoadU32(p)) | (static_cast<std::uint64_t>(LoadU32(p + 4)) << 32);
  return std::bit_cast<double>(bits);
}

// Collects finite points; a finite coordinate beyond float32 is an error
// rather than an infinity that a later step would trip over.
class PointSink {
 public:
  PointSink(const std::string& what, std::size_t expected) : what_(what) {
    cloud_.points.reserve(expected);
  }
  void Add(const double v[3], std::uint64_t index) {
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
      ++non_finite_;
      return;
    }
    constexpr double kMax = std::numeric_limits<float>::max();
    for (int k = 0; k < 3; ++k)
      if (std::abs(v[k]) > kMax)
        STRIDE_THROW_INPUT(what_ << ": point " << index << ": "
                                 << "xyz"[k] << " = " << v[k]
                                 << " is beyond the float32 range of a point coordinate");
    cloud_.points.emplace_back(static_cast<float>(v[0]), static_cast<float>(v[1]),
                               static_cast<float>(v[2]));
  }
  PointCloud Finish(std::uint64_t declared, CloudFileStats* stats) {
    if (cloud_.empty()) {
      if (declared == 0) STRIDE_THROW_INPUT(what_ << ": the cloud holds no point");
      STRIDE_THROW_INPUT(what_ << ": no finite point: all " << declared
                               << " points have a NaN or infinite coordinate");
    }
    if (stats) *stats = {static_cast<std::size_t>(declared), non_finite_};
    return std::move(cloud_);
  }

 private:
  const std::string& what_;
  PointCloud cloud_;
  std::size_t non_finite_{0};
};

PcdHeader ParsePcdHeader(const std::uint8_t* data, std::size_t size, const std::string& what) {
  PcdHeader h;
  std::vector<std::string_view> fields, sizes, types, counts;
  bool have_fields = false, have_size = false, have_type = false, have_count = false;
  bool have_width = false, have_height = false, have_points = false, have_version = false,
       have_viewpoint = false;
  std::uint64_t width = 0, height = 1, points = 0;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> tokens;
  std::size_t pos = 0, total = 0;
  int line_no = 0;
  while (true) {
    if (pos >= size)
      STRIDE_THROW_INPUT(what << ": not a .pcd file: the header has no DATA line (ends after "
                              << line_no << " lines)");
    if (pos > kMaxHeaderBytes)
      STRIDE_THROW_INPUT(what << ": .pcd header: no DATA line in the first " << kMaxHeaderBytes
                              << " bytes");
    const std::size_t nl = text.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? size : nl;
    const std::string_view line = text.substr(pos, end - pos);
    pos = nl == std::string_view::npos ? size : nl + 1;
    ++line_no;
    Tokenize(line, &tokens, kMaxFields + 1, &total);
    if (tokens.empty() || tokens[0].front() == '#') continue;
    const std::string_view key = tokens[0];
    const std::size_t nvalues = total - 1;
    const auto once = [&](bool* seen) {
      if (*seen)
        STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no << ": " << key
                                << " appears twice");
      *seen = true;
    };
    const auto list = [&](std::vector<std::string_view>* out) {
      if (nvalues == 0)
        STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no << ": " << key
                                << " has no value");
      if (nvalues > kMaxFields)
        STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no << ": " << key << " lists "
                                << nvalues << " values; at most " << kMaxFields
                                << " fields are taken");
      out->assign(tokens.begin() + 1, tokens.end());
    };
    const auto unsigned_value = [&](std::uint64_t* out) {
      if (nvalues != 1 || !ParseUnsigned(tokens[1], out))
        STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no << ": " << key
                                << ": expected one non-negative integer, got "
                                << Quote(line.substr(key.size())));
    };
    if (key == "VERSION") {
      once(&have_version);
      if (nvalues != 1)
        STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no
                                << ": VERSION: expected one value (e.g. 0.7)");
    } else if (key == "FIELDS" || key == "COLUMNS") {  // COLUMNS: PCL's name before 0.7
      once(&have_fields);
      list(&fields);
    } else if (key == "SIZE") {
      once(&have_size);
      list(&sizes);
    } else if (key == "TYPE") {
      once(&have_type);
      list(&types);
    } else if (key == "COUNT") {
      once(&have_count);
      list(&counts);
    } else if (key == "WIDTH") {
      once(&have_width);
      unsigned_value(&width);
    } else if (key == "HEIGHT") {
      once(&have_height);
      unsigned_value(&height);
    } else if (key == "POINTS") {
      once(&have_points);
      unsigned_value(&points);
    } else if (key == "VIEWPOINT") {
      once(&have_viewpoint);
      double v = 0;
      bool ok = nvalues == 7;
      for (std::size_t k = 1; ok && k < tokens.size(); ++k) ok = ParseNumber(tokens[k], &v);
      if (!ok)
        STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no
                                << ": VIEWPOINT: expected 7 numbers (tx ty tz qw qx qy qz)");
    } else if (key == "DATA") {
      if (nvalues != 1)
        STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no
                                << ": DATA: expected one of ascii, binary, binary_compressed");
      const std::string_view mode = tokens[1];
      if (mode == "ascii") {
        h.data = PcdData::kAscii;
      } else if (mode == "binary") {
        h.data = PcdData::kBinary;
      } else if (mode == "binary_compressed") {
        STRIDE_THROW_INPUT(what << ": DATA binary_compressed (LZF) is not supported; convert the "
                                   "file to binary first, e.g. `pcl_convert_pcd_ascii_binary IN "
                                   "OUT 1`");
      } else {
        STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no
                                << ": DATA: expected ascii, binary or binary_compressed, got "
                                << Quote(mode));
      }
      h.data_offset = pos;
      h.data_line = line_no;
      break;
    } else {
      STRIDE_THROW_INPUT(what << ": .pcd header line " << line_no << ": unknown keyword "
                              << Quote(key)
                              << " (expected VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, "
                                 "VIEWPOINT, POINTS or DATA)");
    }
  }

  // The header is complete: check that its lines agree.
  if (!have_fields) STRIDE_THROW_INPUT(what << ": .pcd header has no FIELDS line");
  if (!have_size) STRIDE_THROW_INPUT(what << ": .pcd header has no SIZE line");
  if (!have_type) STRIDE_THROW_INPUT(what << ": .pcd header has no TYPE line");
  if (!have_width) STRIDE_THROW_INPUT(what << ": .pcd header has no WIDTH line");
  const auto same_length = [&](const std::vector<std::string_view>& v, const char* key) {
    if (v.size() != fields.size())
      STRIDE_THROW_INPUT(what << ": .pcd header: " << key << " has " << v.size()
                              << " values but FIELDS names " << fields.size());
  };
  same_length(sizes, "SIZE");
  same_length(types, "TYPE");
  if (have_count) same_length(counts, "COUNT");

  if (height != 0 && width > std::numeric_limits<std::uint64_t>::max() / height)
    STRIDE_THROW_INPUT(what << ": .pcd header: WIDTH x HEIGHT (" << width << " x " << height
                            << ") overflows");
  const std::uint64_t grid = width * height;
  if (!have_points) points = grid;
  if (points != grid)
    STRIDE_THROW_INPUT(what << ": .pcd header: POINTS " << points
                            << " disagrees with WIDTH x HEIGHT (" << width << " x " << height
                            << " = " << grid << ")");
  if (points > kMaxCloudPoints)
    STRIDE_THROW_INPUT(what << ": .pcd header: POINTS " << points << " is more than the "
                            << kMaxCloudPoints << " points a cloud file may hold");
  h.points = points;

  h.fields.resize(fields.size());
  for (std::size_t f = 0; f < fields.size(); ++f) {
    PcdField& field = h.fields[f];
    field.name = std::string(fields[f]);
    const std::string name = Quote(fields[f]);
    if (!ParseUnsigned(sizes[f], &field.size))
      STRIDE_THROW_INPUT(what << ": .pcd header: SIZE of field " << name << " is "
                              << Quote(sizes[f]) << " (expected 1, 2, 4 or 8)");
    if (types[f].size() != 1 || std::string_view("IUF").find(types[f][0]) == std::string_view::npos)
      STRIDE_THROW_INPUT(what << ": .pcd header: TYPE of field " << name << " is "
                              << Quote(types[f]) << " (expected I, U or F)");
    field.type = types[f][0];
    const bool size_ok = field.type == 'F' ? (field.size == 4 || field.size == 8)
                                           : (field.size == 1 || field.size == 2 ||
                                              field.size == 4 || field.size == 8);
    if (!size_ok)
      STRIDE_THROW_INPUT(what << ": .pcd header: SIZE of field " << name << " is " << field.size
                              << "; TYPE " << field.type << " takes "
                              << (field.type == 'F' ? "4 or 8" : "1, 2, 4 or 8"));
    if (have_count && (!ParseUnsigned(counts[f], &field.count) || field.count == 0 ||
                       field.count > kMaxRecordBytes))
      STRIDE_THROW_INPUT(what << ": .pcd header: COUNT of field " << name << " is "
                              << Quote(counts[f]) << " (expected an integer in [1, "
                              << kMaxRecordBytes << "])");
    field.offset = h.record_bytes;
    field.column = h.values_per_point;
    // count <= 2^20 and size <= 8 with a running sum capped at 2^20: no overflow.
    h.record_bytes += field.size * field.count;
    h.values_per_point += field.count;
    if (h.record_bytes > kMaxRecordBytes)
      STRIDE_THROW_INPUT(what << ": .pcd header: one point takes more than " << kMaxRecordBytes
                              << " bytes (SIZE x COUNT summed over the fields)");
    for (int k = 0; k < 3; ++k) {
      if (field.name != std::string(1, "xyz"[k])) continue;
      if (h.xyz[k] >= 0)
        STRIDE_THROW_INPUT(what << ": .pcd header: FIELDS names " << name << " twice");
      h.xyz[k] = static_cast<int>(f);
      if (field.type != 'F')
        STRIDE_THROW_INPUT(what << ": .pcd header: field " << name << " has TYPE " << field.type
                                << "; coordinates must be F (float32 or float64)");
      if (field.count != 1)
        STRIDE_THROW_INPUT(what << ": .pcd header: field " << name << " has COUNT " << field.count
                                << "; a coordinate must have COUNT 1");
    }
  }
  for (int k = 0; k < 3; ++k)
    if (h.xyz[k] < 0)
      STRIDE_THROW_INPUT(what << ": .pcd header: FIELDS has no '"
                              << "xyz"[k] << "' (a cloud needs x, y and z)");
  return h;
}

PointCloud DecodePcdBinary(const PcdHeader& h, const std::uint8_t* data, std::size_t size,
                           const std::string& what, CloudFileStats* stats) {
  const std::uint64_t available = size - h.data_offset;
  // points <= 1e8 and record_bytes <= 2^20: the product fits in 64 bits.
  const std::uint64_t needed = h.points * h.record_bytes;
  if (available != needed)
    STRIDE_THROW_INPUT(what << ": DATA binary holds " << available << " bytes; POINTS " << h.points
                            << " of " << h.record_bytes << "-byte records need " << needed
                            << (available < needed ? " (truncated)" : " (extra bytes at the end)"));
  PointSink sink(what, h.points);
  const PcdField* f[3] = {&h.fields[h.xyz[0]], &h.fields[h.xyz[1]], &h.fields[h.xyz[2]]};
  const std::uint8_t* record = data + h.data_offset;
  for (std::uint64_t p = 0; p < h.points; ++p, record += h.record_bytes) {
    const double v[3] = {LoadFloat(record + f[0]->offset, f[0]->size),
                         LoadFloat(record + f[1]->offset, f[1]->size),
                         LoadFloat(record + f[2]->offset, f[2]->size)};
    sink.Add(v, p);
  }
  return sink.Finish(h.points, stats);
}

PointCloud DecodePcdAscii(const PcdHeader& h, const std::uint8_t* data, std::size_t size,
                          const std::string& what, CloudFileStats* stats) {
  const std::uint64_t available = size - h.data_offset;
  // Each value takes at least one character and one separator: refuse a
  // POINTS the data cannot hold before reserving memory for it.
  const std::uint64_t least = h.points == 0 ? 0 : h.points * h.values_per_point * 2 - 1;
  if (available < least)
    STRIDE_THROW_INPUT(what << ": DATA ascii holds " << available << " bytes, too few for POINTS "
                            << h.points << " of " << h.values_per_point
                            << " values each (truncated)");
  const std::string_view text(reinterpret_cast<const char*>(data) + h.data_offset, available);
  const std::uint64_t column[3] = {h.fields[h.xyz[0]].column, h.fields[h.xyz[1]].column,
                                   h.fields[h.xyz[2]].column};
  PointSink sink(what, h.points);
  std::vector<std::string_view> tokens;
  tokens.reserve(h.values_per_point + 1);
  std::size_t pos = 0, total = 0;
  int line_no = h.data_line;
  std::uint64_t p = 0;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    const std::size_t end = nl == std::string_view::npos ? text.size() : nl;
    const std::string_view line = text.substr(pos, end - pos);
    pos = nl == std::string_view::npos ? text.size() : nl + 1;
    ++line_no;
    Tokenize(line, &tokens, h.values_per_point + 1, &total);
    if (total == 0) continue;  // blank lines, as PCL skips them
    if (p == h.points)
      STRIDE_THROW_INPUT(what << ": line " << line_no << ": DATA ascii holds more than POINTS "
                              << h.points << " points");
    if (total != h.values_per_point)
      STRIDE_THROW_INPUT(what << ": line " << line_no << " (point " << p << "): " << total
                              << " values, but FIELDS and COUNT give " << h.values_per_point);
    double v[3] = {0, 0, 0};
    double other = 0;
    for (std::size_t t = 0; t < tokens.size(); ++t) {
      double* out = &other;
      for (int k = 0; k < 3; ++k)
        if (t == column[k]) out = &v[k];
      if (!ParseNumber(tokens[t], out))
        STRIDE_THROW_INPUT(what << ": line " << line_no << " (point " << p << "): value " << t
                                << " is " << Quote(tokens[t]) << ", not a number");
    }
    sink.Add(v, p);
    ++p;
  }
  if (p != h.points)
    STRIDE_THROW_INPUT(what << ": DATA ascii ends after " << p << " of POINTS " << h.points
                            << " points (truncated)");
  return sink.Finish(h.points, stats);
}

std::string Lowercase(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

void SavePointCloudNpy(const PointCloud& cloud, const std::string& path) {
  std::vector<float> xyz;
  xyz.reserve(cloud.size() * 3);
  for (const auto& p : cloud.points) xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
  terrain::WriteNpy(
      path, terrain::NpyArray::From(terrain::DType::kFloat32, {cloud.size(), 3}, xyz.data()));
}

PointCloud DecodePcd(const std::uint8_t* data, std::size_t size, const std::string& what,
                     CloudFileStats* stats) {
  const PcdHeader header = ParsePcdHeader(data, size, what);
  return header.data == PcdData::kBinary ? DecodePcdBinary(header, data, size, what, stats)
                                         : DecodePcdAscii(header, data, size, what, stats);
}

PointCloud DecodeNpyCloud(const std::uint8_t* data, std::size_t size, const std::string& what,
                          CloudFileStats* stats) {
  const terrain::NpyArray a = terrain::DecodeNpy(data, size, what);
  if (a.dtype != terrain::DType::kFloat32 && a.dtype != terrain::DType::kFloat64)
    STRIDE_THROW_INPUT(what << ": points must be float32 or float64, got "
                            << terrain::DTypeName(a.dtype));
  if (a.shape.size() != 2 || a.shape[1] != 3) {
    std::string shape = "(";
    for (std::size_t k = 0; k < a.shape.size(); ++k)
      shape += (k ? ", " : "") + std::to_string(a.shape[k]);
    shape += a.shape.size() == 1 ? ",)" : ")";
    STRIDE_THROW_INPUT(what << ": points must have shape (N, 3) (x, y, z per row), got " << shape);
  }
  const std::size_t n = a.shape[0];
  if (n > kMaxCloudPoints)
    STRIDE_THROW_INPUT(what << ": " << n << " points is more than the " << kMaxCloudPoints
                            << " a cloud file may hold");
  PointSink sink(what, n);
  const std::size_t item = terrain::ItemSize(a.dtype);
  for (std::size_t p = 0; p < n; ++p) {
    const std::uint8_t* row = a.bytes.data() + p * 3 * item;
    const double v[3] = {LoadFloat(row, item), LoadFloat(row + item, item),
                         LoadFloat(row + 2 * item, item)};
    sink.Add(v, p);
  }
  return sink.Finish(n, stats);
}

PointCloud LoadPointCloud(const std::string& path, CloudFileStats* stats) {
  const std::string ext = Lowercase(std::filesystem::path(path).extension().string());
  if (ext != ".npy" && ext != ".pcd")
    STRIDE_THROW_INPUT(path << ": unknown point-cloud file type '" << ext
                            << "' (expected .npy or .pcd)");
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    STRIDE_THROW_INPUT(path << ": is a directory, not a point-cloud file");
  std::ifstream in(path, std::ios::binary);
  if (!in) STRIDE_THROW_INPUT(path << ": cannot read file");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
  if (in.bad()) STRIDE_THROW_INPUT(path << ": cannot read file");
  return ext == ".npy" ? DecodeNpyCloud(bytes.data(), bytes.size(), path, stats)
                       : DecodePcd(bytes.data(), bytes.size(), path, stats);
}

}  // namespace stride::mapping
