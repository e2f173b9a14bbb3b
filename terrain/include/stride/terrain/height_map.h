#pragma once

// HeightMap: a 2.5-D elevation grid with named extra layers (DESIGN.md,
// "Conventions"). Depends on Eigen alone; file formats and pictures are in
// map_io.h and render.h.
//
// Frames and indices: cell (i, j) has its centre at
//   (origin.x + i * resolution, origin.y + j * resolution),
// i runs along +x (rows), j along +y (cols). Cell (i, j) covers the square of
// side `resolution` around its centre. Storage is row-major float32, so
// elevation()(i, j) is element i * cols + j of the buffer — the layout of a
// numpy array [rows, cols]. NaN means unknown.
//
// Invariants: rows, cols >= 1; resolution > 0 and finite; every layer has
// shape rows x cols (checked in release builds too).

#include <Eigen/Core>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace stride::terrain {

/// A cell index; may lie outside a map (see HeightMap::IsInside).
struct CellIndex {
  int i{0};
  int j{0};
  bool operator==(const CellIndex&) const = default;
};

class HeightMap {
 public:
  using Layer = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  /// The name of the elevation layer, which every map has.
  static constexpr const char* kElevation = "elevation";

  /// A map of rows x cols cells with every elevation set to `fill`.
  /// @throws InputError if rows or cols < 1, or resolution is not > 0 and finite,
  ///         or origin is not finite.
  HeightMap(int rows, int cols, double resolution, const Eigen::Vector2d& origin = {0.0, 0.0},
            float fill = 0.0f);

  int rows() const { return static_cast<int>(elevation_.rows()); }
  int cols() const { return static_cast<int>(elevation_.cols()); }
  /// Cell side in m.
  double resolution() const { return resolution_; }
  /// Centre of cell (0, 0) in the map frame, m.
  const Eigen::Vector2d& origin() const { return origin_; }
  /// Size of the covered area along x and y, m (rows * resolution, cols * resolution).
  Eigen::Vector2d Size() const { return {rows() * resolution_, cols() * resolution_}; }

  Layer& elevation() { return elevation_; }
  const Layer& elevation() const { return elevation_; }

  // --- Layers -------------------------------------------------------------
  bool HasLayer(const std::string& name) const;
  /// Any layer by name, "elevation" included.
  /// @throws InputError if absent (the message lists the layers there are).
  Layer& layer(const std::string& name);
  const Layer& layer(const std::string& name) const;
  /// Adds (or replaces) an extra layer filled with `fill` and returns it.
  /// @throws InputError if `name` is empty or "elevation".
  Layer& AddLayer(const std::string& name, float fill = 0.0f);
  /// Adds (or replaces) an extra layer with the given values.
  /// @throws InputError if the shape differs from the map's.
  void SetLayer(const std::string& name, Layer values);
  /// Names of the extra layers (not "elevation"), sorted.
  std::vector<std::string> LayerNames() const;

  // --- Index <-> position -------------------------------------------------
  bool IsInside(const CellIndex& index) const {
    return index.i >= 0 && index.j >= 0 && index.i < rows() && index.j < cols();
  }
  /// Centre of a cell in the map frame (no bounds check; any index maps to a point).
  Eigen::Vector2d CellCenter(const CellIndex& index) const {
    return {origin_.x() + index.i * resolution_, origin_.y() + index.j * resolution_};
  }
  /// The index of the cell whose square contains `position`, inside the map or not.
  CellIndex CellAt(const Eigen::Vector2d& position) const;
  /// The cell containing `position`, or nullopt when the point is outside the map.
  std::optional<CellIndex> IndexAt(const Eigen::Vector2d& position) const;
  /// True when `position` lies in the area covered by the cells.
  bool Contains(const Eigen::Vector2d& position) const { return IndexAt(position).has_value(); }

  // --- Heights ------------------------------------------------------------
  /// Elevation of a cell; @pre IsInside(index).
  float At(const CellIndex& index) const { return elevation_(index.i, index.j); }
  /// Bilinear interpolation of `layer` between the four surrounding cell
  /// centres; in the half-cell border band the nearest border values are used.
  /// NaN if `position` is outside the map or any of the contributing cells
  /// with a non-zero weight is NaN.
  double Interpolate(const Eigen::Vector2d& position, const Layer& layer) const;
  /// Bilinear elevation at `position` (see Interpolate).
  double HeightAt(const Eigen::Vector2d& position) const {
    return Interpolate(position, elevation_);
  }

  /// A rows x cols window starting at cell `first` of this map, with every
  /// layer. Cells of the window that fall outside this map are NaN, so a
  /// window may hang over the border. The window's origin is the centre of
  /// `first`, so positions stay the same in both maps.
  /// @throws InputError if rows or cols < 1.
  HeightMap SubMap(const CellIndex& first, int rows, int cols) const;

  /// Elevation range over known (non-NaN) cells; {NaN, NaN} if none is known.
  std::pair<float, float> ElevationRange() const;

 private:
  void CheckShape(const std::string& name, const Layer& values) const;

  double resolution_;
  Eigen::Vector2d origin_;
  Layer elevation_;
  std::map<std::string, Layer> layers_;
};

}  // namespace stride::terrain
