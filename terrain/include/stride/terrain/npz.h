#pragma once

// NumPy .npy / .npz files: the on-disk format of maps and dataset chunks,
// so that `numpy.load` reads everything stride writes (and the reverse).
// .npz files are zip archives (libzip) of .npy members; written members carry
// a fixed timestamp so the same arrays always give the same bytes.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <vector>

namespace stride::terrain {

enum class DType { kFloat32, kFloat64, kUInt8, kInt32, kUInt32, kInt64, kUInt64, kBool };

/// Bytes per element and the numpy descriptor ("<f4", "|u1", ...).
std::size_t ItemSize(DType dtype);
const char* DTypeDescriptor(DType dtype);
/// A short name for messages: "float32", "uint8", ...
const char* DTypeName(DType dtype);

/// One array: dtype, shape (empty for a scalar) and little-endian C-order bytes.
struct NpyArray {
  DType dtype{DType::kFloat32};
  std::vector<std::size_t> shape;
  std::vector<std::uint8_t> bytes;

  std::size_t Count() const;  ///< product of shape (1 for a scalar)

  template <typename T>
  static NpyArray From(DType dtype, std::vector<std::size_t> shape, const T* data);
  /// The values converted to double (any numeric dtype).
  std::vector<double> ToDoubles() const;
  /// The values converted to float (any numeric dtype).
  std::vector<float> ToFloats() const;
};

template <typename T>
NpyArray NpyArray::From(DType dtype, std::vector<std::size_t> shape, const T* data) {
  NpyArray a;
  a.dtype = dtype;
  a.shape = std::move(shape);
  a.bytes.resize(a.Count() * sizeof(T));
  if (!a.bytes.empty()) std::memcpy(a.bytes.data(), data, a.bytes.size());
  return a;
}

/// Arrays by name, in name order (which is also the member order on disk).
using NpzArrays = std::map<std::string, NpyArray>;

/// Serialises one array as .npy bytes (format version 1.0).
std::vector<std::uint8_t> EncodeNpy(const NpyArray& array);
/// Parses .npy bytes; `what` names the source in messages.
/// @throws InputError on a malformed header, an unsupported dtype, Fortran
///         order, or a data size that does not match the shape.
NpyArray DecodeNpy(const std::uint8_t* data, std::size_t size, const std::string& what);

/// Writes an .npy file. @throws InputError if the file cannot be written.
void WriteNpy(const std::string& path, const NpyArray& array);
/// Reads an .npy file. @throws InputError if unreadable or malformed.
NpyArray ReadNpy(const std::string& path);

/// Writes an .npz archive: to `path`.tmp, then renamed, so a reader never
/// sees a half-written file. `compress` uses deflate (numpy.savez_compressed).
/// @throws InputError if the file cannot be written.
void WriteNpz(const std::string& path, const NpzArrays& arrays, bool compress = true);
/// Reads every member of an .npz archive.
/// @throws InputError if unreadable, not a zip archive, or a member is malformed.
NpzArrays ReadNpz(const std::string& path);
/// Reads every member of an .npz archive held in memory; `what` names it in
/// messages. @throws InputError as ReadNpz.
NpzArrays DecodeNpz(const std::uint8_t* data, std::size_t size, const std::string& what);

}  // namespace stride::terrain
