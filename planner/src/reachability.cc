#include "stride/planner/reachability.h"

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>

#include "stride/core/error.h"
#include "stride/mapping/layers.h"

namespace stride::planner {
namespace {

using Layer = terrain::HeightMap::Layer;

void CheckInputs(const terrain::HeightMap& map, const Layer& foothold) {
  if (foothold.rows() != map.rows() || foothold.cols() != map.cols())
    STRIDE_THROW_INPUT("reachability: foothold layer is "
                       << foothold.rows() << " x " << foothold.cols() << ", the map " << map.rows()
                       << " x " << map.cols());
  if (!map.elevation().allFinite())
    STRIDE_THROW_INPUT("reachability: the map has unknown cells; fill them (map processing) first");
  if (map.HasLayer(mapping::kCeilingLayer)) {
    const Layer& c = map.layer(mapping::kCeilingLayer);
    for (Eigen::Index k = 0; k < c.size(); ++k)
      if (std::isinf(c.data()[k]))
        STRIDE_THROW_INPUT("reachability: ceiling cell "
                           << k << " is " << c.data()[k]
                           << "; expected a height, or NaN where open");
  }
}

// A ceiling column's cell square, [x0, x1] x [y0, y1], and a height far above
// anything the torso reaches: the column's top.
constexpr double kColumnHeight = 100.0;

// Separating-axis test between an oriented box (centre, axes as columns of r,
// half extents) and an axis-aligned box (centre, half extents); touching
// counts as meeting (Gottschalk's 15 axes).
bool BoxMeetsAlignedBox(const Eigen::Vector3d& centre, const Eigen::Matrix3d& r,
                        const Eigen::Vector3d& half, const Eigen::Vector3d& aligned_centre,
                        const Eigen::Vector3d& aligned_half) {
  const Eigen::Vector3d d = centre - aligned_centre;
  const Eigen::Matrix3d a = r.cwiseAbs();
  for (int k = 0; k < 3; ++k) {  // the aligned box's axes
    if (std::abs(d[k]) > aligned_half[k] + a.row(k).dot(half)) return false;
  }
  for (int k = 0; k < 3; ++k) {  // the oriented box's axes
    if (std::abs(r.col(k).dot(d)) > half[k] + a.col(k).dot(aligned_half)) return false;
  }
  for (int i = 0; i < 3; ++i)  // e_i x r_k
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d axis = Eigen::Vector3d::Unit(i).cross(r.col(k));
      if (axis.squaredNorm() < 1e-18) continue;
      const double reach_aligned = aligned_half.dot(axis.cwiseAbs());
      double reach_box = 0;
      for (int m = 0; m < 3; ++m) reach_box += half[m] * std::abs(r.col(m).dot(axis));
      if (std::abs(d.dot(axis)) > reach_aligned + reach_box) return false;
    }
  return true;
}

// The height of the triangulated cell-centre surface at (x, y): each quad
// (i, j)-(i+1, j+1) is split along that diagonal. nullopt off the grid, or
// when `mask` is given and the triangle has a vertex outside it.
std::optional<double> SurfaceHeight(const terrain::HeightMap& map, double x, double y,
                                    const Layer* mask) {
  const double u = (x - map.origin().x()) / map.resolution(),
               v = (y - map.origin().y()) / map.resolution();
  if (!(u >= 0) || !(v >= 0) || u > map.rows() - 1 || v > map.cols() - 1) return std::nullopt;
  const int i = std::min(static_cast<int>(u), map.rows() - 2),
            j = std::min(static_cast<int>(v), map.cols() - 2);
  if (i < 0 || j < 0) return std::nullopt;
  const double fu = u - i, fv = v - j;
  const Layer& h = map.elevation();
  const auto ok = [&](int a, int b) { return !mask || (*mask)(a, b) != 0.0f; };
  if (fu >= fv) {
    if (!ok(i, j) || !ok(i + 1, j) || !ok(i + 1, j + 1)) return std::nullopt;
    return h(i, j) + fu * (h(i + 1, j) - h(i, j)) + fv * (h(i + 1, j + 1) - h(i + 1, j));
  }
  if (!ok(i, j) || !ok(i, j + 1) || !ok(i + 1, j + 1)) return std::nullopt;
  return h(i, j) + fv * (h(i, j + 1) - h(i, j)) + fu * (h(i + 1, j + 1) - h(i, j + 1));
}

// Separating-axis test between an oriented box (centre, axes as columns of
// r, half extents) and the solid prism under a surface triangle, cut off at
// `floor`: exact for two convex polytopes.
bool BoxMeetsPrism(const Eigen::Vector3d& centre, const Eigen::Matrix3d& r,
                   const Eigen::Vector3d& half, const Eigen::Vector3d tri[3], double floor) {
  Eigen::Vector3d v[6];
  for (int k = 0; k < 3; ++k) {
    v[k] = tri[k];
    v[k + 3] = Eigen::Vector3d(tri[k].x(), tri[k].y(), floor);
  }
  const auto separated = [&](const Eigen::Vector3d& axis) {
    const double n2 = axis.squaredNorm();
    if (n2 < 1e-18) return false;
    const double c = centre.dot(axis);
    const double e = half.x() * std::abs(r.col(0).dot(axis)) +
                     half.y() * std::abs(r.col(1).dot(axis)) +
                     half.z() * std::abs(r.col(2).dot(axis));
    double lo = v[0].dot(axis), hi = lo;
    for (int k = 1; k < 6; ++k) {
      const double d = v[k].dot(axis);
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
    return c + e < lo || c - e > hi;
  };
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d edges[4] = {tri[1] - tri[0], tri[2] - tri[1], tri[0] - tri[2], z};
  const Eigen::Vector3d flat[3] = {Eigen::Vector3d(edges[0].x(), edges[0].y(), 0),
                                   Eigen::Vector3d(edges[1].x(), edges[1].y(), 0),
                                   Eigen::Vector3d(edges[2].x(), edges[2].y(), 0)};
  for (int k = 0; k < 3; ++k)
    if (separated(r.col(k))) return false;
  if (separated(edges[0].cross(edges[1])) || separated(z)) return false;
  for (const auto& f : flat)
    if (separated(f.cross(z))) return false;
  for (int k = 0; k < 3; ++k) {
    for (const auto& e : edges)
      if (separated(r.col(k).cross(e))) return false;
    for (const auto& f : flat)
      if (separated(r.col(k).cross(f))) return false;
  }
  return true;
}

}  // namespace

Eigen::Matrix3d Pose3::Rotation() const {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

ReachabilityBoxes ReachabilityBoxes::FromRobot(const RobotDescription& robot) {
  ReachabilityBoxes b;
  b.torso = robot.torso_box;
  b.feet = robot.foot_boxes;
  return b;
}

// --- FCL reference ---------------------------------------------------------------

struct FclReachabilityChecker::Impl {
  using Mesh = fcl::BVHModel<fcl::OBBRSSd>;
  const terrain::HeightMap& map;
  Layer foothold;
  ReachabilityBoxes boxes;
  std::shared_ptr<Mesh> all, steppable, ceiling;
  std::unique_ptr<fcl::CollisionObjectd> all_object, steppable_object, ceiling_object;

  Impl(const terrain::HeightMap& m, const Layer& f, const ReachabilityBoxes& b)
      : map(m), foothold(f), boxes(b) {
    std::vector<fcl::Vector3d> vertices;
    vertices.reserve(static_cast<std::size_t>(map.rows()) * map.cols());
    for (int i = 0; i < map.rows(); ++i)
      for (int j = 0; j < map.cols(); ++j) {
        const auto c = map.CellCenter({i, j});
        vertices.emplace_back(c.x(), c.y(), map.elevation()(i, j));
      }
    std::vector<fcl::Triangle> tris_all, tris_steppable;
    const auto id = [&](int i, int j) { return static_cast<std::size_t>(i) * map.cols() + j; };
    const auto stepp = [&](int i, int j) { return foothold(i, j) != 0.0f; };
    for (int i = 0; i + 1 < map.rows(); ++i)
      for (int j = 0; j + 1 < map.cols(); ++j) {
        const fcl::Triangle lower(id(i, j), id(i + 1, j), id(i + 1, j + 1));
        const fcl::Triangle upper(id(i, j), id(i, j + 1), id(i + 1, j + 1));
        tris_all.push_back(lower);
        tris_all.push_back(upper);
        if (stepp(i, j) && stepp(i + 1, j) && stepp(i + 1, j + 1)) tris_steppable.push_back(lower);
        if (stepp(i, j) && stepp(i, j + 1) && stepp(i + 1, j + 1)) tris_steppable.push_back(upper);
      }
    // The solid under a (possibly holed) surface, as FCL sees it: the top
    // triangles plus vertical walls down to a floor along the edges of the
    // surface's domain, so that a box crossing into the solid from the side
    // meets a wall. A box wholly inside is found by its centre (see Touches).
    const double floor = map.ElevationRange().first - 2.0;
    const auto build = [&](const std::vector<fcl::Triangle>& tris) {
      std::vector<fcl::Vector3d> verts = vertices;
      std::vector<fcl::Triangle> all_tris = tris;
      std::unordered_map<std::uint64_t, int> uses;
      const auto key = [](std::size_t a, std::size_t b) {
        return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
      };
      for (const auto& t : tris)
        for (int k = 0; k < 3; ++k) ++uses[key(t[k], t[(k + 1) % 3])];
      for (const auto& [edge, count] : uses) {
        if (count != 1) continue;
        const std::size_t a = edge >> 32, b = edge & 0xffffffffULL;
        const std::size_t fa = verts.size(), fb = verts.size() + 1;
        verts.emplace_back(vertices[a].x(), vertices[a].y(), floor);
        verts.emplace_back(vertices[b].x(), vertices[b].y(), floor);
        all_tris.emplace_back(a, b, fb);
        all_tris.emplace_back(a, fb, fa);
      }
      auto mesh = std::make_shared<Mesh>();
      mesh->beginModel(static_cast<int>(all_tris.size()), static_cast<int>(verts.size()));
      if (!all_tris.empty()) mesh->addSubModel(verts, all_tris);
      mesh->endModel();
      return mesh;
    };
    all = build(tris_all);
    all_object = std::make_unique<fcl::CollisionObjectd>(all);
    if (!tris_steppable.empty()) {
      steppable = build(tris_steppable);
      steppable_object = std::make_unique<fcl::CollisionObjectd>(steppable);
    }
    if (map.HasLayer(mapping::kCeilingLayer)) BuildCeiling(map.layer(mapping::kCeilingLayer));
  }

  // Every ceiling column as the 12 triangles of its faces (the faces shared
  // by neighbouring columns included, so a box inside their union still
  // crosses a face unless it lies within one column: see TouchesCeiling).
  void BuildCeiling(const Layer& c) {
    std::vector<fcl::Vector3d> verts;
    std::vector<fcl::Triangle> tris;
    const double half = 0.5 * map.resolution();
    for (int i = 0; i < map.rows(); ++i)
      for (int j = 0; j < map.cols(); ++j) {
        if (std::isnan(c(i, j))) continue;
        const auto centre = map.CellCenter({i, j});
        const std::size_t v0 = verts.size();
        for (int k = 0; k < 8; ++k)
          verts.emplace_back(centre.x() + ((k & 1) ? half : -half),
                             centre.y() + ((k & 2) ? half : -half),
                             (k & 4) ? c(i, j) + kColumnHeight : double(c(i, j)));
        // Faces by corner bits: x (1), y (2), z (4).
        const int faces[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                 {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
        for (const auto& f : faces) {
          tris.emplace_back(v0 + f[0], v0 + f[1], v0 + f[2]);
          tris.emplace_back(v0 + f[0], v0 + f[2], v0 + f[3]);
        }
      }
    if (tris.empty()) return;
    ceiling = std::make_shared<Mesh>();
    ceiling->beginModel(static_cast<int>(tris.size()), static_cast<int>(verts.size()));
    ceiling->addSubModel(verts, tris);
    ceiling->endModel();
    ceiling_object = std::make_unique<fcl::CollisionObjectd>(ceiling);
  }

  // True when FCL finds the box crossing a face of `object`.
  static bool Crosses(const BoxDescription& box, const Eigen::Vector3d& centre,
                      const Eigen::Matrix3d& r, const fcl::CollisionObjectd& object) {
    auto shape = std::make_shared<fcl::Boxd>(box.size.x(), box.size.y(), box.size.z());
    fcl::Transform3d tf = fcl::Transform3d::Identity();
    tf.linear() = r;
    tf.translation() = centre;
    fcl::CollisionObjectd query(shape, tf);
    fcl::CollisionRequestd request;
    fcl::CollisionResultd result;
    fcl::collide(&query, &object, request, result);
    return result.isCollision();
  }

  bool TouchesCeiling(const BoxDescription& box, const Eigen::Vector3d& p,
                      const Eigen::Matrix3d& r) const {
    if (!ceiling_object) return false;
    const Eigen::Vector3d centre = p + r * box.center;
    if (Crosses(box, centre, r, *ceiling_object)) return true;
    // No face crossed: the box is outside every column or inside one.
    if (const auto cell = map.IndexAt(centre.head<2>())) {
      const float c = map.layer(mapping::kCeilingLayer)(cell->i, cell->j);
      return !std::isnan(c) && centre.z() >= c;
    }
    return false;
  }

  // True when the box touches the solid under the surface (restricted to
  // steppable triangles with `steppable_only`).
  bool Touches(const BoxDescription& box, const Eigen::Vector3d& p, const Eigen::Matrix3d& r,
               bool steppable_only) const {
    const fcl::CollisionObjectd* terrain =
        steppable_only ? steppable_object.get() : all_object.get();
    if (!terrain) return false;
    const Eigen::Vector3d centre = p + r * box.center;
    if (Crosses(box, centre, r, *terrain)) return true;
    // No crossing of the solid's boundary: the box is wholly outside or
    // wholly inside it, and its centre tells which.
    const auto h = SurfaceHeight(map, centre.x(), centre.y(), steppable_only ? &foothold : nullptr);
    if (h && centre.z() <= *h) return true;
    return false;
  }
};

FclReachabilityChecker::FclReachabilityChecker(const terrain::HeightMap& map, const Layer& foothold,
                                               const ReachabilityBoxes& boxes) {
  CheckInputs(map, foothold);
  impl_ = std::make_unique<Impl>(map, foothold, boxes);
}

FclReachabilityChecker::~FclReachabilityChecker() = default;

ReachabilityResult FclReachabilityChecker::Check(const Pose3& pose) const {
  const Eigen::Matrix3d r = pose.Rotation();
  ReachabilityResult out;
  out.torso_clear = !impl_->Touches(impl_->boxes.torso, pose.position, r, false) &&
                    !impl_->TouchesCeiling(impl_->boxes.torso, pose.position, r);
  for (std::size_t k = 0; k < out.foot_contact.size(); ++k)
    out.foot_contact[k] = impl_->Touches(impl_->boxes.feet[k], pose.position, r, true);
  return out;
}

// --- Grid checker ----------------------------------------------------------------

GridReachabilityChecker::GridReachabilityChecker(const terrain::HeightMap& map,
                                                 const Layer& foothold,
                                                 const ReachabilityBoxes& boxes)
    : map_(map), foothold_(foothold), raw_foothold_(foothold), boxes_(boxes) {
  CheckInputs(map, foothold);
  if (map.HasLayer(mapping::kCeilingLayer)) ceiling_ = &map.layer(mapping::kCeilingLayer);
  // The steppable surface is the triangulated one over steppable cell
  // centres (as the FCL reference builds it: a triangle exists when its three
  // corners are steppable). A cell centre is a foothold sample when the
  // surface reaches it: it is steppable and one of its six triangles exists.
  const int rows = map.rows(), cols = map.cols();
  const auto stepp = [&](int a, int b) {
    return a >= 0 && b >= 0 && a < rows && b < cols && foothold(a, b) != 0.0f;
  };
  // The other two corners of each triangle around (i, j).
  const int tri[6][4] = {{1, 0, 1, 1},  {0, 1, 1, 1},    {-1, 0, 0, 1},
                         {0, -1, 1, 0}, {-1, -1, 0, -1}, {-1, -1, -1, 0}};
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      bool reached = false;
      for (int k = 0; k < 6 && !reached && stepp(i, j); ++k)
        reached = stepp(i + tri[k][0], j + tri[k][1]) && stepp(i + tri[k][2], j + tri[k][3]);
      foothold_(i, j) = reached ? 1.0f : 0.0f;
    }
  const int tile_rows = (rows + kTile - 1) / kTile;
  tile_cols_ = (cols + kTile - 1) / kTile;
  tile_max_.assign(static_cast<std::size_t>(tile_rows) * tile_cols_,
                   -std::numeric_limits<float>::infinity());
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      float& m = tile_max_[static_cast<std::size_t>(i / kTile) * tile_cols_ + j / kTile];
      m = std::max(m, map.elevation()(i, j));
    }
}

GridReachabilityChecker::CellRange GridReachabilityChecker::BoxCells(
    const BoxDescription& box, const Eigen::Vector3d& p, const Eigen::Matrix3d& r) const {
  const Eigen::Vector3d centre = p + r * box.center;
  // xy bounding rectangle of the rotated box.
  const Eigen::Vector3d extent = r.cwiseAbs() * (box.size / 2);
  const double res = map_.resolution();
  return {static_cast<int>(std::ceil((centre.x() - extent.x() - map_.origin().x()) / res)),
          static_cast<int>(std::floor((centre.x() + extent.x() - map_.origin().x()) / res)),
          static_cast<int>(std::ceil((centre.y() - extent.y() - map_.origin().y()) / res)),
          static_cast<int>(std::floor((centre.y() + extent.y() - map_.origin().y()) / res))};
}

std::vector<GridReachabilityChecker::CellRange> GridReachabilityChecker::ReadRanges(
    const Pose3& pose) const {
  const Eigen::Matrix3d r = pose.Rotation();
  // Touches reads one cell around the centres it tests (the triangles, the
  // foothold samples' neighbours); HitsCeiling's cells lie within that ring
  // too. The tile maxima span more cells, but only to skip exact tests that
  // would find nothing.
  std::vector<CellRange> ranges;
  ranges.reserve(1 + boxes_.feet.size());
  const auto add = [&](const BoxDescription& box) {
    const CellRange c = BoxCells(box, pose.position, r);
    ranges.push_back({c.i0 - 1, c.i1 + 1, c.j0 - 1, c.j1 + 1});
  };
  add(boxes_.torso);
  for (const BoxDescription& foot : boxes_.feet) add(foot);
  return ranges;
}

bool GridReachabilityChecker::Touches(const BoxDescription& box, const Eigen::Vector3d& p,
                                      const Eigen::Matrix3d& r, const Layer* mask) const {
  const Eigen::Vector3d centre = p + r * box.center;
  const Eigen::Vector3d half = box.size / 2;
  const CellRange cells = BoxCells(box, p, r);
  const int i0 = std::max(0, cells.i0), i1 = std::min(map_.rows() - 1, cells.i1);
  const int j0 = std::max(0, cells.j0), j1 = std::min(map_.cols() - 1, cells.j1);
  // The box's lowest point. Below it, a cell centre cannot reach into the
  // box, nor a triangle: when every height the tests below read (rows
  // i0 - 1 .. i1 + 1, columns j0 - 1 .. j1 + 1) is lower, nothing touches.
  double lowest = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 8; ++k)
    lowest = std::min(lowest, centre.z() + ((k & 1) ? 1 : -1) * r(2, 0) * half.x() +
                                  ((k & 2) ? 1 : -1) * r(2, 1) * half.y() +
                                  ((k & 4) ? 1 : -1) * r(2, 2) * half.z());
  {
    const int ti0 = std::max(0, i0 - 1) / kTile, ti1 = std::min(map_.rows() - 1, i1 + 1) / kTile;
    const int tj0 = std::max(0, j0 - 1) / kTile, tj1 = std::min(map_.cols() - 1, j1 + 1) / kTile;
    float top = -std::numeric_limits<float>::infinity();
    for (int ti = ti0; ti <= ti1; ++ti)
      for (int tj = tj0; tj <= tj1; ++tj)
        top = std::max(top, tile_max_[static_cast<std::size_t>(ti) * tile_cols_ + tj]);
    if (top < lowest) return false;
  }
  // Along the vertical line through (x, y): q(t) = a + t b in the box frame.
  const Eigen::Vector3d b = r.transpose() * Eigen::Vector3d::UnitZ();
  for (int i = i0; i <= i1; ++i) {
    for (int j = j0; j <= j1; ++j) {
      if (mask && (*mask)(i, j) == 0.0f) continue;
      // Below the box's lowest point the column cannot reach into it.
      const double height = map_.elevation()(i, j);
      if (height < lowest) continue;
      const Eigen::Vector2d c = map_.CellCenter({i, j});
      const Eigen::Vector3d a = r.transpose() * (Eigen::Vector3d(c.x(), c.y(), 0.0) - centre);
      double lo = -std::numeric_limits<double>::infinity(),
             hi = std::numeric_limits<double>::infinity();
      bool empty = false;
      for (int k = 0; k < 3 && !empty; ++k) {
        if (std::abs(b[k]) < 1e-12) {
          empty = std::abs(a[k]) > half[k];
        } else {
          double t0 = (-half[k] - a[k]) / b[k], t1 = (half[k] - a[k]) / b[k];
          if (t0 > t1) std::swap(t0, t1);
          lo = std::max(lo, t0);
          hi = std::min(hi, t1);
          empty = lo > hi;
        }
      }
      if (!empty && height >= lo) return true;
    }
  }
  // No cell centre under the box reaches into it. The surface between the
  // centres still may (a box edge within a cell of the terrain): test the
  // solid under each nearby triangle that is high enough, exactly.
  const auto& h = map_.elevation();
  const auto usable = [&](int a, int b) { return !mask || raw_foothold_(a, b) != 0.0f; };
  const int a0 = std::max(0, i0 - 1), a1 = std::min(map_.rows() - 2, i1);
  const int b0 = std::max(0, j0 - 1), b1 = std::min(map_.cols() - 2, j1);
  for (int a = a0; a <= a1; ++a) {
    for (int b = b0; b <= b1; ++b) {
      // The quad's two triangles, split along (a, b)-(a+1, b+1) as in the FCL mesh.
      const int corners[2][3][2] = {{{0, 0}, {1, 0}, {1, 1}}, {{0, 0}, {0, 1}, {1, 1}}};
      for (const auto& t : corners) {
        Eigen::Vector3d tri[3];
        bool exists = true;
        double top = -std::numeric_limits<double>::infinity();
        for (int k = 0; k < 3; ++k) {
          const int ci = a + t[k][0], cj = b + t[k][1];
          exists = exists && usable(ci, cj);
          const Eigen::Vector2d c = map_.CellCenter({ci, cj});
          tri[k] = Eigen::Vector3d(c.x(), c.y(), h(ci, cj));
          top = std::max(top, tri[k].z());
        }
        if (!exists || top < lowest) continue;
        if (BoxMeetsPrism(centre, r, half, tri, std::min(lowest, tri[0].z()) - 1.0)) return true;
      }
    }
  }
  return false;
}

bool GridReachabilityChecker::HitsCeiling(const BoxDescription& box, const Eigen::Vector3d& p,
                                          const Eigen::Matrix3d& r) const {
  const Eigen::Vector3d centre = p + r * box.center;
  const Eigen::Vector3d half = box.size / 2;
  const Eigen::Vector3d extent = r.cwiseAbs() * half;
  const double top = centre.z() + extent.z();
  const double res = map_.resolution();
  // Cells whose square [centre - res/2, centre + res/2] meets the footprint's bounding rectangle.
  const auto first = [&](double lo, double origin) {
    return static_cast<int>(std::floor((lo - origin) / res + 0.5));
  };
  const int i0 = std::max(0, first(centre.x() - extent.x(), map_.origin().x()));
  const int i1 = std::min(map_.rows() - 1, first(centre.x() + extent.x(), map_.origin().x()));
  const int j0 = std::max(0, first(centre.y() - extent.y(), map_.origin().y()));
  const int j1 = std::min(map_.cols() - 1, first(centre.y() + extent.y(), map_.origin().y()));
  const Layer& c = *ceiling_;
  for (int i = i0; i <= i1; ++i)
    for (int j = j0; j <= j1; ++j) {
      const float under = c(i, j);
      if (!(under <= top)) continue;  // NaN (open) or above the box
      const Eigen::Vector2d xy = map_.CellCenter({i, j});
      const Eigen::Vector3d column_centre(xy.x(), xy.y(), under + 0.5 * kColumnHeight);
      const Eigen::Vector3d column_half(0.5 * res, 0.5 * res, 0.5 * kColumnHeight);
      if (BoxMeetsAlignedBox(centre, r, half, column_centre, column_half)) return true;
    }
  return false;
}

ReachabilityResult GridReachabilityChecker::Check(const Pose3& pose) const {
  const Eigen::Matrix3d r = pose.Rotation();
  ReachabilityResult out;
  out.torso_clear = !Touches(boxes_.torso, pose.position, r, nullptr) &&
                    !(ceiling_ && HitsCeiling(boxes_.torso, pose.position, r));
  for (std::size_t k = 0; k < out.foot_contact.size(); ++k)
    out.foot_contact[k] = Touches(boxes_.feet[k], pose.position, r, &foothold_);
  return out;
}

bool GridReachabilityChecker::IsValid(const Pose3& pose) const {
  const Eigen::Matrix3d r = pose.Rotation();
  for (const BoxDescription& foot : boxes_.feet)
    if (!Touches(foot, pose.position, r, &foothold_)) return false;
  return !Touches(boxes_.torso, pose.position, r, nullptr) &&
         !(ceiling_ && HitsCeiling(boxes_.torso, pose.position, r));
}

}  // namespace stride::planner
