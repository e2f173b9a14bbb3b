#include "stride/terrain/npz.h"

#include <zip.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>

#include "stride/core/atomic_file.h"
#include "stride/core/error.h"

namespace stride::terrain {
namespace {

struct DTypeInfo {
  DType dtype;
  const char* descr;
  const char* name;
  std::size_t size;
};

constexpr DTypeInfo kDTypes[] = {
    {DType::kFloat32, "<f4", "float32", 4}, {DType::kFloat64, "<f8", "float64", 8},
    {DType::kUInt8, "|u1", "uint8", 1},     {DType::kInt32, "<i4", "int32", 4},
    {DType::kUInt32, "<u4", "uint32", 4},   {DType::kInt64, "<i8", "int64", 8},
    {DType::kUInt64, "<u8", "uint64", 8},   {DType::kBool, "|b1", "bool", 1},
};

const DTypeInfo& Info(DType d) {
  for (const auto& i : kDTypes)
    if (i.dtype == d) return i;
  STRIDE_CHECK_MSG(false, "unknown dtype " << static_cast<int>(d));
  return kDTypes[0];
}

// Value of `key` in a numpy header dict, e.g. 'descr': '<f4' -> <f4.
std::string HeaderField(const std::string& header, const std::string& key,
                        const std::string& what) {
  const std::string quoted = "'" + key + "'";
  const auto k = header.find(quoted);
  if (k == std::string::npos) STRIDE_THROW_INPUT(what << ": .npy header has no '" << key << "'");
  auto p = header.find(':', k + quoted.size());
  if (p == std::string::npos) STRIDE_THROW_INPUT(what << ": malformed .npy header");
  ++p;
  while (p < header.size() && header[p] == ' ') ++p;
  if (p >= header.size()) STRIDE_THROW_INPUT(what << ": malformed .npy header");
  if (header[p] == '\'') {
    const auto e = header.find('\'', p + 1);
    if (e == std::string::npos) STRIDE_THROW_INPUT(what << ": malformed .npy header");
    return header.substr(p + 1, e - p - 1);
  }
  if (header[p] == '(') {
    const auto e = header.find(')', p);
    if (e == std::string::npos) STRIDE_THROW_INPUT(what << ": malformed .npy header");
    return header.substr(p + 1, e - p - 1);
  }
  auto e = header.find_first_of(",}", p);
  if (e == std::string::npos) STRIDE_THROW_INPUT(what << ": malformed .npy header");
  return header.substr(p, e - p);
}

template <typename T>
void Convert(const NpyArray& a, std::vector<T>* out) {
  const std::size_t n = a.Count();
  out->resize(n);
  const auto* b = a.bytes.data();
  for (std::size_t k = 0; k < n; ++k) {
    switch (a.dtype) {
#define STRIDE_CASE(D, C)                          \
  case D: {                                        \
    C v;                                           \
    std::memcpy(&v, b + k * sizeof(C), sizeof(C)); \
    (*out)[k] = static_cast<T>(v);                 \
    break;                                         \
  }
      STRIDE_CASE(DType::kFloat32, float)
      STRIDE_CASE(DType::kFloat64, double)
      STRIDE_CASE(DType::kUInt8, std::uint8_t)
      STRIDE_CASE(DType::kInt32, std::int32_t)
      STRIDE_CASE(DType::kUInt32, std::uint32_t)
      STRIDE_CASE(DType::kInt64, std::int64_t)
      STRIDE_CASE(DType::kUInt64, std::uint64_t)
      STRIDE_CASE(DType::kBool, std::uint8_t)
#undef STRIDE_CASE
    }
  }
}

std::string ZipMessage(zip_t* archive) {
  const char* s = archive ? zip_strerror(archive) : nullptr;
  return s ? s : "unknown zip error";
}

}  // namespace

std::size_t ItemSize(DType dtype) { return Info(dtype).size; }
const char* DTypeDescriptor(DType dtype) { return Info(dtype).descr; }
const char* DTypeName(DType dtype) { return Info(dtype).name; }

std::size_t NpyArray::Count() const {
  std::size_t n = 1;
  for (std::size_t s : shape) n *= s;
  return n;
}

std::vector<double> NpyArray::ToDoubles() const {
  std::vector<double> out;
  Convert(*this, &out);
  return out;
}

std::vector<float> NpyArray::ToFloats() const {
  std::vector<float> out;
  Convert(*this, &out);
  return out;
}

std::vector<std::uint8_t> EncodeNpy(const NpyArray& array) {
  STRIDE_CHECK_MSG(array.bytes.size() == array.Count() * ItemSize(array.dtype),
                   "array bytes do not match shape");
  std::ostringstream dict;
  dict << "{'descr': '" << DTypeDescriptor(array.dtype) << "', 'fortran_order': False, 'shape': (";
  for (std::size_t k = 0; k < array.shape.size(); ++k) {
    dict << array.shape[k];
    if (array.shape.size() == 1 || k + 1 < array.shape.size()) dict << ",";
    if (k + 1 < array.shape.size()) dict << " ";
  }
  dict << "), }";
  std::string header = dict.str();
  // Magic (6) + version (2) + length (2) + header, padded with spaces to a
  // multiple of 64 and ended by a newline, as numpy writes it.
  const std::size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  STRIDE_CHECK(header.size() <= 65535);
  // Sized once and filled with memcpy (GCC 12 warns falsely on chained vector inserts).
  std::vector<std::uint8_t> out(10 + header.size() + array.bytes.size());
  const std::uint8_t magic[8] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
  std::memcpy(out.data(), magic, 8);
  out[8] = static_cast<std::uint8_t>(header.size() & 0xff);
  out[9] = static_cast<std::uint8_t>(header.size() >> 8);
  std::memcpy(out.data() + 10, header.data(), header.size());
  if (!array.bytes.empty())
    std::memcpy(out.data() + 10 + header.size(), array.bytes.data(), array.bytes.size());
  return out;
}

NpyArray DecodeNpy(const std::uint8_t* data, std::size_t size, const std::string& what) {
  if (size < 10 || std::memcmp(data, "\x93NUMPY", 6) != 0)
    STRIDE_THROW_INPUT(what << ": not an .npy array (bad magic)");
  const int major = data[6];
  std::size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = data[8] | (static_cast<std::size_t>(data[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (size < 12) STRIDE_THROW_INPUT(what << ": truncated .npy header");
    header_len = data[8] | (static_cast<std::size_t>(data[9]) << 8) |
                 (static_cast<std::size_t>(data[10]) << 16) |
                 (static_cast<std::size_t>(data[11]) << 24);
    offset = 12;
  } else {
    STRIDE_THROW_INPUT(what << ": unsupported .npy format version " << major);
  }
  if (header_len > size - offset) STRIDE_THROW_INPUT(what << ": truncated .npy header");
  const std::string header(reinterpret_cast<const char*>(data + offset), header_len);
  const std::string descr = HeaderField(header, "descr", what);
  const std::string fortran = HeaderField(header, "fortran_order", what);
  const std::string shape_text = HeaderField(header, "shape", what);

  NpyArray a;
  bool known = false;
  for (const auto& i : kDTypes) {
    // numpy writes single-byte types as '|u1' and sometimes '<u1'.
    const bool same = descr == i.descr || (i.size == 1 && descr.size() == 3 &&
                                           descr.substr(1) == std::string(i.descr).substr(1));
    if (same) {
      a.dtype = i.dtype;
      known = true;
    }
  }
  if (!known)
    STRIDE_THROW_INPUT(what << ": unsupported dtype '" << descr
                            << "' (expected little-endian float32/64, (u)int8/32/64 or bool)");
  if (fortran.find("False") == std::string::npos)
    STRIDE_THROW_INPUT(
        what << ": Fortran-order arrays are not supported; save a C-contiguous array");

  std::stringstream dims(shape_text);
  std::string item;
  std::size_t count = 1;
  while (std::getline(dims, item, ',')) {
    const auto first = item.find_first_not_of(' ');
    if (first == std::string::npos) continue;
    char* end = nullptr;
    const unsigned long long v = std::strtoull(item.c_str() + first, &end, 10);
    if (end == item.c_str() + first ||
        item.find_first_not_of(' ', end - item.c_str()) != std::string::npos)
      STRIDE_THROW_INPUT(what << ": malformed shape (" << shape_text << ")");
    if (v != 0 && count > std::numeric_limits<std::size_t>::max() / v)
      STRIDE_THROW_INPUT(what << ": shape (" << shape_text << ") is too large");
    count *= v;
    a.shape.push_back(v);
  }
  const std::size_t item_size = ItemSize(a.dtype);
  if (count > std::numeric_limits<std::size_t>::max() / item_size)
    STRIDE_THROW_INPUT(what << ": shape (" << shape_text << ") is too large");
  const std::size_t expected = count * item_size;
  const std::size_t available = size - offset - header_len;
  if (available != expected)
    STRIDE_THROW_INPUT(what << ": data holds " << available << " bytes, shape (" << shape_text
                            << ") of " << DTypeName(a.dtype) << " needs " << expected);
  a.bytes.assign(data + offset + header_len, data + size);
  return a;
}

void WriteNpy(const std::string& path, const NpyArray& array) {
  const auto bytes = EncodeNpy(array);
  WriteFileAtomically(path, bytes.data(), bytes.size());
}

NpyArray ReadNpy(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) STRIDE_THROW_INPUT(path << ": cannot read file");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                  std::istreambuf_iterator<char>());
  return DecodeNpy(bytes.data(), bytes.size(), path);
}

void WriteNpz(const std::string& path, const NpzArrays& arrays, bool compress) {
  const std::string tmp = path + ".tmp";
  std::remove(tmp.c_str());
  int err = 0;
  zip_t* archive = zip_open(tmp.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  if (!archive)
    STRIDE_THROW_INPUT(path << ": cannot write (check that the directory exists and is writable)");
  // Sources must stay alive until zip_close, which writes everything.
  std::vector<std::vector<std::uint8_t>> buffers;
  buffers.reserve(arrays.size());
  const auto fail = [&](const std::string& why) {
    zip_discard(archive);
    std::remove(tmp.c_str());
    STRIDE_THROW_INPUT(path << ": cannot write: " << why);
  };
  for (const auto& [name, array] : arrays) {
    buffers.push_back(EncodeNpy(array));
    const auto& buf = buffers.back();
    zip_source_t* src = zip_source_buffer(archive, buf.data(), buf.size(), 0);
    if (!src) fail(ZipMessage(archive));
    const zip_int64_t index = zip_file_add(archive, (name + ".npy").c_str(), src, ZIP_FL_ENC_UTF_8);
    if (index < 0) {
      zip_source_free(src);
      fail(ZipMessage(archive));
    }
    // A fixed timestamp (1980-01-01, the zip epoch) keeps the bytes reproducible.
    zip_file_set_dostime(archive, static_cast<zip_uint64_t>(index), 0, (1 << 5) | 1, 0);
    zip_set_file_compression(archive, static_cast<zip_uint64_t>(index),
                             compress ? ZIP_CM_DEFLATE : ZIP_CM_STORE, compress ? 6 : 0);
  }
  if (zip_close(archive) != 0) fail(ZipMessage(archive));
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    STRIDE_THROW_INPUT(path << ": cannot write: " << ec.message());
  }
}

namespace {

// Every member of an open archive; `what` names it in messages.
NpzArrays ReadMembers(zip_t* archive, const std::string& what) {
  std::unique_ptr<zip_t, decltype(&zip_discard)> guard(archive, zip_discard);
  NpzArrays arrays;
  const zip_int64_t n = zip_get_num_entries(archive, 0);
  for (zip_int64_t k = 0; k < n; ++k) {
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat_index(archive, k, 0, &st) != 0 || !(st.valid & ZIP_STAT_NAME) ||
        !(st.valid & ZIP_STAT_SIZE))
      STRIDE_THROW_INPUT(what << ": corrupt zip entry " << k);
    std::string name = st.name;
    if (name.size() < 4 || name.substr(name.size() - 4) != ".npy")
      STRIDE_THROW_INPUT(what << ": member '" << name << "' is not an .npy array");
    name.resize(name.size() - 4);
    constexpr zip_uint64_t kMaxMember = 1ULL << 34;
    if (st.size > kMaxMember) STRIDE_THROW_INPUT(what << ": member '" << name << "' is too large");
    zip_file_t* file = zip_fopen_index(archive, k, 0);
    if (!file)
      STRIDE_THROW_INPUT(what << ": cannot open member '" << name << "': " << ZipMessage(archive));
    std::unique_ptr<zip_file_t, decltype(&zip_fclose)> file_guard(file, zip_fclose);
    // Read in steps, growing with what really arrives: the size in the zip
    // directory is the file's claim, and a few hostile bytes can claim 16 GB.
    std::vector<std::uint8_t> bytes;
    constexpr zip_uint64_t kStep = 1 << 20;
    while (bytes.size() < st.size) {
      const std::size_t have = bytes.size();
      const std::size_t want = static_cast<std::size_t>(std::min<zip_uint64_t>(kStep, st.size - have));
      bytes.resize(have + want);
      const zip_int64_t got = zip_fread(file, bytes.data() + have, want);
      if (got < 0 || static_cast<zip_uint64_t>(got) != want)
        STRIDE_THROW_INPUT(what << ": member '" << name << "' is truncated or corrupt");
    }
    arrays[name] = DecodeNpy(bytes.data(), bytes.size(), what + ":" + name);
  }
  return arrays;
}

std::string ZipErrorText(int code) {
  zip_error_t error;
  zip_error_init_with_code(&error, code);
  const std::string why = zip_error_strerror(&error);
  zip_error_fini(&error);
  return why;
}

}  // namespace

NpzArrays ReadNpz(const std::string& path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) STRIDE_THROW_INPUT(path << ": cannot read file");
  }
  int err = 0;
  zip_t* archive = zip_open(path.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &err);
  if (!archive)
    STRIDE_THROW_INPUT(path << ": not a readable .npz (zip) file: " << ZipErrorText(err));
  return ReadMembers(archive, path);
}

NpzArrays DecodeNpz(const std::uint8_t* data, std::size_t size, const std::string& what) {
  zip_error_t error;
  zip_error_init(&error);
  zip_source_t* source = zip_source_buffer_create(data, size, 0, &error);
  if (!source) {
    zip_error_fini(&error);
    STRIDE_THROW_INPUT(what << ": cannot read the .npz bytes");
  }
  zip_t* archive = zip_open_from_source(source, ZIP_RDONLY | ZIP_CHECKCONS, &error);
  if (!archive) {
    zip_source_free(source);  // not taken over by a failed open
    const std::string why = zip_error_strerror(&error);
    zip_error_fini(&error);
    STRIDE_THROW_INPUT(what << ": not a readable .npz (zip) file: " << why);
  }
  zip_error_fini(&error);
  return ReadMembers(archive, what);
}

}  // namespace stride::terrain
