#pragma once

// Files of a dataset directory (DESIGN.md, "Dataset"): manifest.json,
// chunks/chunk-NNNNNNN.npz and, beside each chunk, a small
// chunks/chunk-NNNNNNN.json record (its sample range, sha256 and label
// aggregates) from which any process rebuilds the manifest. Records are
// what lets S shard processes fill one directory without sharing state.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace stride::datagen {

/// "chunks/chunk-0000042.npz" (relative to the dataset directory).
std::string ChunkFileName(std::int64_t chunk);
/// "chunks/chunk-0000042.json".
std::string ChunkRecordName(std::int64_t chunk);

/// Lower-case hex sha256 of a file's bytes. @throws InputError if unreadable.
std::string Sha256OfFile(const std::string& path);
/// Lower-case hex sha256 of a string.
std::string Sha256OfString(const std::string& bytes);

/// @throws InputError if the file is unreadable or not JSON.
nlohmann::json ReadJsonFile(const std::string& path);
/// Writes to a temporary name, then renames. @throws InputError on failure.
void WriteJsonFileAtomic(const std::string& path, const nlohmann::json& value);

/// An exclusive lock on DIR/.lock held for the object's lifetime (flock;
/// processes on one machine or on a shared file system that supports it).
class DirectoryLock {
 public:
  explicit DirectoryLock(const std::string& directory);
  ~DirectoryLock();
  DirectoryLock(const DirectoryLock&) = delete;
  DirectoryLock& operator=(const DirectoryLock&) = delete;

 private:
  int fd_{-1};
};

/// Key paths ("datagen.trials") whose values differ between two JSON trees,
/// with both values, e.g. "datagen.trials: 12 -> 8".
std::vector<std::string> DiffJson(const nlohmann::json& before, const nlohmann::json& after);

}  // namespace stride::datagen
