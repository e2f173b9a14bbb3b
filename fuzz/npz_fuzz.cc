// Fuzz target: the .npy and .npz readers (terrain/npz.h) and the map-file
// checks behind `--map` (terrain::HeightMapFromArrays). An input starting
// with the .npy magic is one array; anything else is read as an .npz map
// file, in memory (DecodeNpz, which shares ReadNpz's member reading).

#include <cstring>

#include "fuzz_target.h"
#include "stride/terrain/map_io.h"
#include "stride/terrain/npz.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace stride::terrain;
  StrideFuzzRun("npz_fuzz", [&] {
    if (size >= 6 && std::memcmp(data, "\x93NUMPY", 6) == 0) {
      const NpyArray a = DecodeNpy(data, size, "fuzz.npy");
      (void)a.ToDoubles();
      return;
    }
    const NpzArrays arrays = DecodeNpz(data, size, "fuzz.npz");
    const HeightMap map = HeightMapFromArrays(arrays, "fuzz.npz");
    (void)map;
  });
  return 0;
}

std::vector<std::vector<std::uint8_t>> StrideFuzzBuiltinSeeds() {
  // One float32 array; the map seeds are in fuzz/corpus/npz.
  const float v[6] = {0, 1, 2, 3, 4, 5};
  return {stride::terrain::EncodeNpy(
      stride::terrain::NpyArray::From(stride::terrain::DType::kFloat32, {2, 3}, v))};
}
