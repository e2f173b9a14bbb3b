#pragma once

// Files that readers never see half-written: the bytes go to PATH.tmp, which
// is then renamed to PATH (atomic on POSIX file systems).

#include <cstddef>
#include <string>

namespace stride {

/// @throws InputError naming `path`: it cannot be created (a missing or
///         read-only directory), the write failed (disk full), or the rename failed.
///         No temporary file is left behind.
void WriteFileAtomically(const std::string& path, const void* data, std::size_t size);

inline void WriteFileAtomically(const std::string& path, const std::string& bytes) {
  WriteFileAtomically(path, bytes.data(), bytes.size());
}

}  // namespace stride
