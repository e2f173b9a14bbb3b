#pragma once

// A strict reader of safetensors files: 8-byte little-endian header length N,
// N bytes of JSON header ({name: {dtype, shape, data_offsets: [begin, end]},
// "__metadata__": {string: string}}), then the raw little-endian data.
//
// Everything the format allows to go wrong is an InputError naming the file:
// header length out of bounds, invalid JSON, duplicate names, unknown dtype or
// keys, shape x itemsize != byte span (overflow-checked), spans that overlap,
// leave gaps or the file, and trailing bytes. Every tensor is converted to
// float32 on reading (F64, F16, BF16, and the integer dtypes, e.g. the I64
// BatchNorm counters of a raw PyTorch state_dict); `dtype` keeps what was stored.

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace stride::inference {

/// One tensor, converted to float32, C order.
struct StoredTensor {
  std::string dtype;                ///< dtype as stored ("F32", "F16", "BF16", "F64")
  std::vector<std::int64_t> shape;  ///< empty for a scalar
  std::vector<float> values;        ///< product(shape) values

  std::int64_t Count() const;
};

struct SafetensorsFile {
  std::map<std::string, StoredTensor> tensors;
  std::map<std::string, std::string> metadata;  ///< "__metadata__" (may be empty)
};

/// Largest header accepted (the format's own limit is 100 MB).
inline constexpr std::uint64_t kMaxSafetensorsHeader = 100u << 20;

/// Parses safetensors bytes; `what` names the source in messages.
/// @throws InputError on any violation of the format (see the file comment).
SafetensorsFile ParseSafetensors(const std::uint8_t* data, std::size_t size,
                                 const std::string& what);

/// Reads and parses a file.
/// @throws InputError if it cannot be read or is malformed.
SafetensorsFile ReadSafetensors(const std::string& path);

/// Serialises float32 tensors and metadata (tensors in name order). Used by
/// tests and tools; the Python exporter writes the same layout.
std::vector<std::uint8_t> EncodeSafetensors(const SafetensorsFile& file);

}  // namespace stride::inference
