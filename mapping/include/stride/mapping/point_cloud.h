#pragma once

// Point clouds: what a depth sensor gives and the mapper takes. Points are in
// the map frame (m, z up), float32 as sensors write them.
//
// Files:
//  - .npy: float32 or float64, shape N x 3 (x, y, z), C order. `stride scan`
//    writes float32.
//  - .pcd (the Point Cloud Library's format, version 0.7 and the older
//    headers PCL still reads): header lines VERSION, FIELDS, SIZE, TYPE,
//    COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS, DATA ('#' starts a comment;
//    VERSION, COUNT (all 1), HEIGHT (1), VIEWPOINT and POINTS (WIDTH x
//    HEIGHT) may be left out, as old writers did). DATA ascii (one point a
//    line) or binary (little-endian records of every field, packed, in FIELDS
//    order); binary_compressed is refused with a message saying so. Fields x,
//    y, z must be of TYPE F, SIZE 4 or 8, COUNT 1; any other field (rgb,
//    intensity, normals, '_' padding) of TYPE I, U (SIZE 1, 2, 4, 8) or F
//    (SIZE 4, 8) and any COUNT is read past.
//
// Points with a non-finite coordinate (PCL's organised clouds mark missing
// returns with NaN) are dropped and counted (CloudFileStats). A finite
// coordinate beyond float32's range is an error, not a silent infinity.
// Anything malformed is refused with an InputError naming the file and the
// header field or point: never a crash, a silent truncation or an allocation
// the data cannot back (counts are checked against the bytes there are first).

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace stride::mapping {

struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
};

/// What a cloud file held besides the points it gave.
struct CloudFileStats {
  std::size_t points_in_file{0};  ///< points the file declares (and holds)
  std::size_t non_finite{0};      ///< of them dropped for a NaN or infinite coordinate
};

/// The most points a file may declare: a bound on what a reader allocates
/// (1.2 GB of points); far beyond any single scan.
inline constexpr std::size_t kMaxCloudPoints = 100'000'000;

/// Writes `cloud` as a float32 N x 3 .npy file.
/// @throws InputError if the file cannot be written.
void SavePointCloudNpy(const PointCloud& cloud, const std::string& path);

/// Reads a .npy or .pcd file (by extension, any case); `stats`, when given,
/// receives the declared and the dropped point counts.
/// @throws InputError naming the file and what is wrong: unreadable, an
///         unknown extension, a malformed header, missing x/y/z fields, an
///         unsupported type or DATA mode, a size that does not match the
///         header, or no finite point at all.
PointCloud LoadPointCloud(const std::string& path, CloudFileStats* stats = nullptr);

/// The points of .pcd bytes held in memory; `what` names them in messages.
/// @throws InputError as LoadPointCloud.
PointCloud DecodePcd(const std::uint8_t* data, std::size_t size, const std::string& what,
                     CloudFileStats* stats = nullptr);

/// The points of .npy bytes held in memory (float32 or float64, N x 3);
/// `what` names them in messages.
/// @throws InputError as LoadPointCloud, and for another dtype or shape.
PointCloud DecodeNpyCloud(const std::uint8_t* data, std::size_t size, const std::string& what,
                          CloudFileStats* stats = nullptr);

}  // namespace stride::mapping
