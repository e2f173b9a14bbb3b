#include "stride/core/atomic_file.h"

#include <cstdio>
#include <filesystem>

#include "stride/core/error.h"

namespace stride {

void WriteFileAtomically(const std::string& path, const void* data, std::size_t size) {
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f)
    STRIDE_THROW_INPUT(path << ": cannot write (check that the directory exists and is writable)");
  const bool written = size == 0 || std::fwrite(data, 1, size, f) == size;
  const bool closed = std::fclose(f) == 0;
  if (!written || !closed) {
    std::remove(tmp.c_str());
    STRIDE_THROW_INPUT(path << ": write failed (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    STRIDE_THROW_INPUT(path << ": cannot write: " << ec.message());
  }
}

}  // namespace stride
