// Fuzz target: the point-cloud readers (mapping/point_cloud.h) and the mapper
// behind `stride map from-cloud`. An input starting with the .npy magic goes
// to DecodeNpyCloud, anything else to DecodePcd; a cloud that decodes is then
// mapped (ceiling filter, rays, overhang rule) into at most 2^16 cells, so
// that extreme coordinates reach the traversal too.

#include <cstring>
#include <string>

#include "fuzz_target.h"
#include "stride/mapping/cloud_mapper.h"
#include "stride/mapping/point_cloud.h"
#include "stride/terrain/npz.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace stride::mapping;
  StrideFuzzRun("pcd_fuzz", [&] {
    const bool npy = size >= 6 && std::memcmp(data, "\x93NUMPY", 6) == 0;
    CloudFileStats stats;
    const PointCloud cloud = npy ? DecodeNpyCloud(data, size, "fuzz.npy", &stats)
                                 : DecodePcd(data, size, "fuzz.pcd", &stats);
    if (cloud.empty() || stats.points_in_file < cloud.size() + stats.non_finite) std::abort();
    CloudMapperOptions options;
    options.resolution = 0.1;
    options.max_cells = 1 << 16;
    const Eigen::Vector3d origin = cloud.points[0].cast<double>() + Eigen::Vector3d(0.3, -0.2, 0.5);
    const stride::terrain::HeightMap map = MapPointClouds({{cloud, origin}}, options);
    (void)map;
  });
  return 0;
}

std::vector<std::vector<std::uint8_t>> StrideFuzzBuiltinSeeds() {
  // One tiny cloud of each kind; the file seeds are in fuzz/corpus/pcd.
  const std::string ascii =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n"
      "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n0 0 0\n1 0.5 0.1\n";
  const float v[6] = {0, 0, 0, 1, 0.5f, 0.1f};
  return {std::vector<std::uint8_t>(ascii.begin(), ascii.end()),
          stride::terrain::EncodeNpy(
              stride::terrain::NpyArray::From(stride::terrain::DType::kFloat32, {2, 3}, v))};
}
