#include "stride/inference/safetensors.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <vector>

#include "strict_json.h"
#include "stride/core/error.h"

namespace stride::inference {
namespace {

using nlohmann::json;

std::size_t ItemSize(const std::string& dtype) {
  if (dtype == "F32" || dtype == "I32" || dtype == "U32") return 4;
  if (dtype == "F16" || dtype == "BF16" || dtype == "I16" || dtype == "U16") return 2;
  if (dtype == "F64" || dtype == "I64" || dtype == "U64") return 8;
  if (dtype == "I8" || dtype == "U8" || dtype == "BOOL") return 1;
  return 0;
}

// An integer element (little-endian, `bytes` wide) as float.
float IntegerToFloat(const std::uint8_t* p, std::size_t bytes, bool is_signed) {
  std::uint64_t v = 0;
  for (std::size_t i = bytes; i-- > 0;) v = (v << 8) | p[i];
  if (is_signed && bytes < 8 && (v >> (8 * bytes - 1)) != 0) v |= ~std::uint64_t{0} << (8 * bytes);
  return is_signed ? static_cast<float>(static_cast<std::int64_t>(v)) : static_cast<float>(v);
}

float HalfToFloat(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  const std::uint32_t exponent = (h >> 10) & 0x1fu;
  const std::uint32_t mantissa = h & 0x3ffu;
  float magnitude;
  if (exponent == 0) {
    magnitude = std::ldexp(static_cast<float>(mantissa), -24);  // zero or subnormal
  } else if (exponent == 31) {
    magnitude = mantissa == 0 ? std::numeric_limits<float>::infinity()
                              : std::numeric_limits<float>::quiet_NaN();
  } else {
    magnitude = std::ldexp(static_cast<float>(mantissa | 0x400u), static_cast<int>(exponent) - 25);
  }
  std::uint32_t bits;
  std::memcpy(&bits, &magnitude, 4);
  bits |= sign;
  float out;
  std::memcpy(&out, &bits, 4);
  return out;
}

float BFloatToFloat(std::uint16_t b) {
  const std::uint32_t bits = static_cast<std::uint32_t>(b) << 16;
  float out;
  std::memcpy(&out, &bits, 4);
  return out;
}

// Little-endian loads (the format is little-endian whatever the host).
std::uint64_t LoadU64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

void Convert(const std::string& dtype, const std::uint8_t* src, std::int64_t count, float* dst) {
  if (dtype[0] == 'I' || dtype[0] == 'U' || dtype == "BOOL") {
    const std::size_t item = ItemSize(dtype);
    for (std::int64_t i = 0; i < count; ++i)
      dst[i] = IntegerToFloat(src + item * i, item, dtype[0] == 'I');
    return;
  }
  for (std::int64_t i = 0; i < count; ++i) {
    if (dtype == "F32") {
      const std::uint32_t bits = static_cast<std::uint32_t>(src[4 * i]) |
                                 static_cast<std::uint32_t>(src[4 * i + 1]) << 8 |
                                 static_cast<std::uint32_t>(src[4 * i + 2]) << 16 |
                                 static_cast<std::uint32_t>(src[4 * i + 3]) << 24;
      std::memcpy(&dst[i], &bits, 4);
    } else if (dtype == "F64") {
      const std::uint64_t bits = LoadU64(src + 8 * i);
      double d;
      std::memcpy(&d, &bits, 8);
      dst[i] = static_cast<float>(d);
    } else {
      const std::uint16_t h =
          static_cast<std::uint16_t>(src[2 * i] | static_cast<std::uint16_t>(src[2 * i + 1]) << 8);
      dst[i] = dtype == "F16" ? HalfToFloat(h) : BFloatToFloat(h);
    }
  }
}

struct Span {
  std::uint64_t begin;
  std::uint64_t end;
  std::string name;
};

}  // namespace

json ParseStrictJson(const char* begin, const char* end, const std::string& where) {
  std::vector<std::set<std::string>> open_objects;
  std::string duplicate;
  const json::parser_callback_t callback = [&](int /*depth*/, json::parse_event_t event,
                                               json& parsed) {
    if (event == json::parse_event_t::object_start) {
      open_objects.emplace_back();
    } else if (event == json::parse_event_t::object_end) {
      if (!open_objects.empty()) open_objects.pop_back();
    } else if (event == json::parse_event_t::key && !open_objects.empty() && parsed.is_string()) {
      const std::string key = parsed.get<std::string>();
      if (!open_objects.back().insert(key).second && duplicate.empty()) duplicate = key;
    }
    return true;
  };
  json parsed;
  try {
    parsed = json::parse(begin, end, callback);
  } catch (const json::exception& e) {
    STRIDE_THROW_INPUT(where << " is not valid JSON (" << e.what() << ")");
  }
  if (!duplicate.empty()) STRIDE_THROW_INPUT(where << ": duplicate key '" << duplicate << "'");
  return parsed;
}

std::int64_t StoredTensor::Count() const {
  std::int64_t n = 1;
  for (const std::int64_t d : shape) n *= d;
  return n;
}

SafetensorsFile ParseSafetensors(const std::uint8_t* data, std::size_t size,
                                 const std::string& what) {
  if (size < 8)
    STRIDE_THROW_INPUT(what << ": truncated: " << size
                            << " bytes, a safetensors file has at least 8");
  const std::uint64_t header_size = LoadU64(data);
  if (header_size < 2 || header_size > kMaxSafetensorsHeader)
    STRIDE_THROW_INPUT(what << ": header length " << header_size << " outside [2, "
                            << kMaxSafetensorsHeader << "]");
  if (header_size > size - 8)
    STRIDE_THROW_INPUT(what << ": header length " << header_size
                            << " runs past the end of the file (" << size - 8
                            << " bytes after the length)");
  const char* text = reinterpret_cast<const char*>(data + 8);
  if (text[0] != '{')
    STRIDE_THROW_INPUT(what << ": header must be a JSON object starting with '{'");
  const json header = ParseStrictJson(text, text + header_size, what + ": header");
  if (!header.is_object()) STRIDE_THROW_INPUT(what << ": header must be a JSON object");

  const std::uint8_t* payload = data + 8 + header_size;
  const std::uint64_t payload_size = size - 8 - header_size;

  SafetensorsFile file;
  std::vector<Span> spans;
  for (const auto& [name, entry] : header.items()) {
    if (name == "__metadata__") {
      if (!entry.is_object())
        STRIDE_THROW_INPUT(what << ": __metadata__ must be an object of strings");
      for (const auto& [key, value] : entry.items()) {
        if (!value.is_string())
          STRIDE_THROW_INPUT(what << ": __metadata__['" << key << "'] must be a string, got "
                                  << value.type_name());
        file.metadata[key] = value.get<std::string>();
      }
      continue;
    }
    const std::string where = what + ": tensor '" + name + "'";
    if (name.empty()) STRIDE_THROW_INPUT(what << ": a tensor has an empty name");
    if (!entry.is_object()) STRIDE_THROW_INPUT(where << " must be an object");
    for (const auto& [key, value] : entry.items()) {
      (void)value;
      if (key != "dtype" && key != "shape" && key != "data_offsets")
        STRIDE_THROW_INPUT(where << ": unknown key '" << key
                                 << "' (expected dtype, shape, data_offsets)");
    }
    if (!entry.contains("dtype") || !entry["dtype"].is_string())
      STRIDE_THROW_INPUT(where << ": 'dtype' must be a string");
    StoredTensor tensor;
    tensor.dtype = entry["dtype"].get<std::string>();
    const std::size_t item = ItemSize(tensor.dtype);
    if (item == 0)
      STRIDE_THROW_INPUT(
          where << ": dtype must be one of F64, F32, F16, BF16, I64, I32, I16, I8, U64, "
                   "U32, U16, U8, BOOL, got '"
                << tensor.dtype << "'");
    if (!entry.contains("shape") || !entry["shape"].is_array())
      STRIDE_THROW_INPUT(where << ": 'shape' must be an array of non-negative integers");
    std::uint64_t count = 1;
    bool overflow = false;
    for (const json& d : entry["shape"]) {
      if (!d.is_number_unsigned())
        STRIDE_THROW_INPUT(where << ": 'shape' must be an array of non-negative integers, got "
                                 << entry["shape"].dump());
      const std::uint64_t dim = d.get<std::uint64_t>();
      if (dim > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
        overflow = true;
      else if (dim != 0 && count > std::numeric_limits<std::uint64_t>::max() / dim)
        overflow = true;
      else
        count *= dim;
      tensor.shape.push_back(static_cast<std::int64_t>(std::min<std::uint64_t>(
          dim, static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))));
    }
    if (overflow || count > std::numeric_limits<std::uint64_t>::max() / item)
      STRIDE_THROW_INPUT(where << ": shape " << entry["shape"].dump() << " overflows");
    const std::uint64_t bytes = count * item;
    if (!entry.contains("data_offsets") || !entry["data_offsets"].is_array() ||
        entry["data_offsets"].size() != 2 || !entry["data_offsets"][0].is_number_unsigned() ||
        !entry["data_offsets"][1].is_number_unsigned())
      STRIDE_THROW_INPUT(where << ": 'data_offsets' must be [begin, end] (non-negative integers)");
    const std::uint64_t begin = entry["data_offsets"][0].get<std::uint64_t>();
    const std::uint64_t end = entry["data_offsets"][1].get<std::uint64_t>();
    if (begin > end)
      STRIDE_THROW_INPUT(where << ": data_offsets [" << begin << ", " << end
                               << "] has begin > end");
    if (end > payload_size)
      STRIDE_THROW_INPUT(where << ": data_offsets [" << begin << ", " << end
                               << "] lie outside the file's " << payload_size << " data bytes");
    if (end - begin != bytes)
      STRIDE_THROW_INPUT(where << ": shape " << entry["shape"].dump() << " of " << tensor.dtype
                               << " needs " << bytes << " bytes, data_offsets span "
                               << end - begin);
    spans.push_back({begin, end, name});
    tensor.values.resize(count);
    Convert(tensor.dtype, payload + begin, static_cast<std::int64_t>(count), tensor.values.data());
    file.tensors.emplace(name, std::move(tensor));
  }

  // Spans must tile the data exactly: no overlap, no gap, no trailing bytes.
  std::sort(spans.begin(), spans.end(), [](const Span& a, const Span& b) {
    return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
  });
  std::uint64_t cursor = 0;
  for (const Span& s : spans) {
    if (s.begin < cursor)
      STRIDE_THROW_INPUT(what << ": tensor '" << s.name << "' data [" << s.begin << ", " << s.end
                              << ") overlaps the previous tensor (which ends at " << cursor << ")");
    if (s.begin > cursor)
      STRIDE_THROW_INPUT(what << ": gap of " << s.begin - cursor << " bytes before tensor '"
                              << s.name << "' (data must be contiguous)");
    cursor = s.end;
  }
  if (cursor != payload_size)
    STRIDE_THROW_INPUT(what << ": " << payload_size - cursor
                            << " trailing bytes after the last tensor");
  return file;
}

SafetensorsFile ReadSafetensors(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) STRIDE_THROW_INPUT(path << ": cannot open weights file");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                  std::istreambuf_iterator<char>());
  if (in.bad()) STRIDE_THROW_INPUT(path << ": read error");
  return ParseSafetensors(bytes.data(), bytes.size(), path);
}

std::vector<std::uint8_t> EncodeSafetensors(const SafetensorsFile& file) {
  json header = json::object();
  std::uint64_t offset = 0;
  for (const auto& [name, tensor] : file.tensors) {
    const std::uint64_t bytes = tensor.values.size() * 4;
    header[name] = {
        {"dtype", "F32"}, {"shape", tensor.shape}, {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  if (!file.metadata.empty()) header["__metadata__"] = file.metadata;
  std::string text = header.dump();
  while (text.size() % 8 != 0) text.push_back(' ');
  std::vector<std::uint8_t> out(8 + text.size() + offset);
  const std::uint64_t n = text.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<std::uint8_t>(n >> (8 * i));
  std::memcpy(out.data() + 8, text.data(), text.size());
  std::uint8_t* dst = out.data() + 8 + text.size();
  for (const auto& [name, tensor] : file.tensors) {
    for (const float v : tensor.values) {
      std::uint32_t bits;
      std::memcpy(&bits, &v, 4);
      for (int i = 0; i < 4; ++i) *dst++ = static_cast<std::uint8_t>(bits >> (8 * i));
    }
  }
  return out;
}

}  // namespace stride::inference
