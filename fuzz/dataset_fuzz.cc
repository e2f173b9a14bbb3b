// Fuzz target: `stride dataset info`'s reader (datagen::InspectDataset) of a
// dataset directory from elsewhere: its manifest.json and a chunk .npz.
//
// Input: the manifest's bytes, then optionally a NUL byte and chunk 0's bytes
// (JSON text holds no NUL). Every "@SHA256@" in the manifest becomes the
// chunk's sha256, so mutations reach the chunk reader instead of stopping at
// the checksum. The harness writes both into a directory of its own and
// inspects it.

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "fuzz_target.h"
#include "stride/datagen/dataset_files.h"
#include "stride/datagen/dataset_info.h"

namespace {

namespace fs = std::filesystem;

const fs::path& Directory() {
  static const fs::path dir = [] {
    std::string tmpl = (fs::temp_directory_path() / "stride-dataset-fuzz-XXXXXX").string();
    if (mkdtemp(tmpl.data()) == nullptr) std::abort();
    fs::create_directories(fs::path(tmpl) / "chunks");
    return fs::path(tmpl);
  }();
  return dir;
}

void Write(const fs::path& path, const char* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(data, static_cast<std::streamsize>(size));
  if (!out) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const char* text = reinterpret_cast<const char*>(data);
  const char* nul = std::find(text, text + size, '\0');
  std::string manifest(text, nul);
  const fs::path dir = Directory();
  const fs::path chunk = dir / stride::datagen::ChunkFileName(0);
  std::error_code ec;
  fs::remove(chunk, ec);
  if (nul != text + size) {
    const std::string bytes(nul + 1, text + size);
    Write(chunk, bytes.data(), bytes.size());
    const std::string sha = stride::datagen::Sha256OfString(bytes);
    for (std::size_t at = manifest.find("@SHA256@"); at != std::string::npos;
         at = manifest.find("@SHA256@", at + sha.size()))
      manifest.replace(at, 8, sha);
  }
  Write(dir / "manifest.json", manifest.data(), manifest.size());
  StrideFuzzRun("dataset_fuzz", [&] {
    (void)stride::datagen::InspectDataset(dir.string(), 2);
  });
  return 0;
}

std::vector<std::vector<std::uint8_t>> StrideFuzzBuiltinSeeds() { return {}; }  // fuzz/corpus/dataset
