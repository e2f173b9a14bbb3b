#include "stride/datagen/dataset_files.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <sys/file.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>

#include "stride/core/atomic_file.h"
#include "stride/core/error.h"

namespace stride::datagen {
namespace {

std::string Hex(const unsigned char* digest, unsigned int n) {
  static const char* kDigits = "0123456789abcdef";
  std::string s(2 * n, '0');
  for (unsigned int k = 0; k < n; ++k) {
    s[2 * k] = kDigits[digest[k] >> 4];
    s[2 * k + 1] = kDigits[digest[k] & 15];
  }
  return s;
}

struct DigestContext {
  DigestContext() : ctx(EVP_MD_CTX_new()) {
    STRIDE_CHECK(ctx != nullptr);
    STRIDE_CHECK(EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr) == 1);
  }
  ~DigestContext() { EVP_MD_CTX_free(ctx); }
  void Update(const void* data, std::size_t n) {
    STRIDE_CHECK(EVP_DigestUpdate(ctx, data, n) == 1);
  }
  std::string Final() {
    unsigned char digest[EVP_MAX_MD_SIZE];
    unsigned int n = 0;
    STRIDE_CHECK(EVP_DigestFinal_ex(ctx, digest, &n) == 1);
    return Hex(digest, n);
  }
  EVP_MD_CTX* ctx;
};

void Flatten(const nlohmann::json& j, const std::string& prefix,
             std::map<std::string, std::string>* out) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it)
      Flatten(it.value(), prefix.empty() ? it.key() : prefix + "." + it.key(), out);
  } else {
    (*out)[prefix] = j.dump();
  }
}

}  // namespace

std::string ChunkFileName(std::int64_t chunk) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "chunks/chunk-%07lld.npz", static_cast<long long>(chunk));
  return buf;
}

std::string ChunkRecordName(std::int64_t chunk) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "chunks/chunk-%07lld.json", static_cast<long long>(chunk));
  return buf;
}

std::string Sha256OfFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) STRIDE_THROW_INPUT(path << ": cannot read file");
  DigestContext d;
  std::vector<char> buf(1 << 16);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (in.gcount() > 0) d.Update(buf.data(), static_cast<std::size_t>(in.gcount()));
  }
  return d.Final();
}

std::string Sha256OfString(const std::string& bytes) {
  DigestContext d;
  d.Update(bytes.data(), bytes.size());
  return d.Final();
}

nlohmann::json ReadJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) STRIDE_THROW_INPUT(path << ": cannot read file");
  std::stringstream text;
  text << in.rdbuf();
  try {
    return nlohmann::json::parse(text.str());
  } catch (const nlohmann::json::exception& e) {
    STRIDE_THROW_INPUT(path << ": not valid JSON: " << e.what());
  }
}

void WriteJsonFileAtomic(const std::string& path, const nlohmann::json& value) {
  WriteFileAtomically(path, value.dump(1) + "\n");
}

DirectoryLock::DirectoryLock(const std::string& directory) {
  const std::string path = directory + "/.lock";
  fd_ = ::open(path.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
  if (fd_ < 0) STRIDE_THROW_INPUT(directory << ": cannot create the lock file " << path);
  while (::flock(fd_, LOCK_EX) != 0) {
    if (errno != EINTR) {
      ::close(fd_);
      STRIDE_THROW_INPUT(directory << ": cannot lock " << path);
    }
  }
}

DirectoryLock::~DirectoryLock() {
  if (fd_ >= 0) {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
}

std::vector<std::string> DiffJson(const nlohmann::json& before, const nlohmann::json& after) {
  std::map<std::string, std::string> a, b;
  Flatten(before, "", &a);
  Flatten(after, "", &b);
  std::vector<std::string> diff;
  for (const auto& [k, v] : a) {
    const auto it = b.find(k);
    if (it == b.end()) {
      diff.push_back(k + ": " + v + " -> (absent)");
    } else if (it->second != v) {
      diff.push_back(k + ": " + v + " -> " + it->second);
    }
  }
  for (const auto& [k, v] : b)
    if (!a.count(k)) diff.push_back(k + ": (absent) -> " + v);
  return diff;
}

}  // namespace stride::datagen
