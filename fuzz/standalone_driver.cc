// A main() for the fuzz targets where libFuzzer is not available (GCC builds,
// the test suite): replays every input it is given (files, or directories of
// them: the committed corpora and regression inputs), then feeds the target
// seeded random mutations of those inputs and of the target's built-in seeds
// (bit flips, byte writes, truncation, insertion, length-field edits, digit
// and token swaps in a text header, odd floats) for a given time. No coverage
// guidance: that is libFuzzer's (scripts/fuzz.sh).
//
//   <target> [--seconds S] [--seed N] [FILE|DIR ...]
//   <target> --write-seeds DIR     (the built-in seeds, as files)
//
// Exits 0 when nothing crashed. A crash aborts (the sanitizers say where);
// the input that crashed is written first to crash-<target>-<run> in the
// working directory, as libFuzzer does, to become a regression input.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

#include <csignal>

#include "fuzz_target.h"

namespace {

namespace fs = std::filesystem;

// The input being run, for the abort handler.
const std::vector<std::uint8_t>* g_current = nullptr;
char g_crash_path[512] = "crash";

extern "C" void WriteCrashingInput(int sig) {
  if (g_current != nullptr) {
    const int fd = ::open(g_crash_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ssize_t ignored = ::write(fd, g_current->data(), g_current->size());
      (void)ignored;
      ::close(fd);
      const char note[] = "standalone driver: crashing input written to ";
      ignored = ::write(2, note, sizeof note - 1);
      ignored = ::write(2, g_crash_path, std::strlen(g_crash_path));
      ignored = ::write(2, "\n", 1);
    }
  }
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

void Run(const std::vector<std::uint8_t>& input, const char* argv0, std::uint64_t run) {
  g_current = &input;
  std::snprintf(g_crash_path, sizeof g_crash_path, "crash-%s-%llu",
                fs::path(argv0).filename().c_str(), static_cast<unsigned long long>(run));
  LLVMFuzzerTestOneInput(input.data(), input.size());
  g_current = nullptr;
}

std::vector<std::uint8_t> ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {(std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()};
}

// Mutations aimed at stride's formats: a little-endian length first (the
// safetensors header, an .npy header length), then text (JSON, YAML, an .npy
// dict), then binary data; a generic byte edit is always possible.
void Mutate(std::vector<std::uint8_t>& b, std::mt19937_64& rng) {
  auto pick = [&](std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(rng() % n); };
  const int edits = 1 + static_cast<int>(rng() % 4);
  for (int k = 0; k < edits; ++k) {
    std::uint64_t header = 0;
    for (int i = 7; i >= 0 && b.size() >= 8; --i) header = (header << 8) | b[i];
    const std::size_t header_end =
        b.size() >= 8 ? static_cast<std::size_t>(std::min<std::uint64_t>(
                            b.size(), 8 + std::min<std::uint64_t>(header, b.size())))
                      : 0;
    switch (rng() % 9) {
      case 0:
        if (!b.empty()) b[pick(b.size())] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
        break;
      case 1:
        if (!b.empty()) b[pick(b.size())] = static_cast<std::uint8_t>(rng());
        break;
      case 2:
        b.resize(pick(b.size() + 1));
        break;
      case 3:
        b.insert(b.begin() + pick(b.size() + 1), static_cast<std::uint8_t>(rng()));
        break;
      case 4:
        if (b.size() >= 8) b[pick(4)] = static_cast<std::uint8_t>(rng());
        break;   // header length
      case 5: {  // a digit inside the JSON header
        if (header_end > 8) {
          const std::size_t i = 8 + pick(header_end - 8);
          if (b[i] >= '0' && b[i] <= '9') b[i] = static_cast<std::uint8_t>('0' + rng() % 10);
        }
        break;
      }
      case 6: {  // a JSON token character
        static const char tokens[] = "{}[]\",:-0123456789eE.tfn ";
        if (header_end > 8)
          b[8 + pick(header_end - 8)] = static_cast<std::uint8_t>(tokens[pick(sizeof tokens - 1)]);
        break;
      }
      case 7: {  // a float in the data section set to something odd
        static const float odd[] = {NAN, INFINITY, -INFINITY, 0.0f, -1.0f, 1e30f, 1e-30f};
        if (b.size() >= header_end + 4 && b.size() > header_end) {
          const std::size_t i = header_end + pick((b.size() - header_end) / 4) * 4;
          if (i + 4 <= b.size()) std::memcpy(&b[i], &odd[pick(7)], 4);
        }
        break;
      }
      default: {  // duplicate a span of the header
        if (header_end > 16) {
          const std::size_t from = 8 + pick(header_end - 8), len = 1 + pick(16);
          if (from + len <= header_end) {
            const std::vector<std::uint8_t> span(b.begin() + from, b.begin() + from + len);
            b.insert(b.begin() + from, span.begin(), span.end());
          }
        }
        break;
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 0.0;
  std::uint64_t seed = 1;
  std::vector<fs::path> inputs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--seconds" && i + 1 < argc) {
      seconds = std::atof(argv[++i]);
    } else if (a == "--seed" && i + 1 < argc) {
      seed = std::strtoull(argv[++i], nullptr, 10);
    } else if (a == "--write-seeds" && i + 1 < argc) {
      const fs::path dir = argv[++i];
      fs::create_directories(dir);
      int k = 0;
      for (const auto& bytes : StrideFuzzBuiltinSeeds())
        std::ofstream(dir / ("builtin-" + std::to_string(k++) + ".bin"), std::ios::binary)
            .write(reinterpret_cast<const char*>(bytes.data()),
                   static_cast<std::streamsize>(bytes.size()));
      return 0;
    } else if (fs::is_directory(a)) {
      std::vector<fs::path> files;
      for (const auto& e : fs::recursive_directory_iterator(a))
        if (e.is_regular_file()) files.push_back(e.path());
      std::sort(files.begin(), files.end());
      inputs.insert(inputs.end(), files.begin(), files.end());
    } else if (fs::is_regular_file(a)) {
      inputs.emplace_back(a);
    } else {
      std::fprintf(stderr, "%s: cannot read %s\n", argv[0], a.c_str());
      return 2;
    }
  }
  std::signal(SIGABRT, WriteCrashingInput);
  std::signal(SIGSEGV, WriteCrashingInput);
  // Every given input first, each once: the corpora and the regression inputs.
  std::vector<std::vector<std::uint8_t>> corpus;
  std::uint64_t runs = 0;
  for (const fs::path& p : inputs) {
    corpus.push_back(ReadBytes(p));
    Run(corpus.back(), argv[0], runs++);
  }
  for (auto& s : StrideFuzzBuiltinSeeds()) {
    Run(s, argv[0], runs++);
    corpus.push_back(std::move(s));
  }
  std::printf("%s: replayed %zu inputs, no crash\n", argv[0], corpus.size());
  if (seconds <= 0 || corpus.empty()) return 0;
  std::mt19937_64 rng(seed);
  const auto start = std::chrono::steady_clock::now();
  const std::uint64_t replayed = runs;
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() <
         seconds) {
    std::vector<std::uint8_t> input = corpus[rng() % corpus.size()];
    Mutate(input, rng);
    Run(input, argv[0], runs++);
  }
  runs -= replayed;
  std::printf("%s: %llu mutated inputs in %.0f s, no crash (seed %llu)\n", argv[0],
              static_cast<unsigned long long>(runs), seconds,
              static_cast<unsigned long long>(seed));
  return 0;
}
