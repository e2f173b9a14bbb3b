#pragma once

// Height-map processing before planning (paper, "Height Map Processing"):
// unknown cells filled (FillUnknownHeights; the cost network's map pass
// needs a full map), a foothold layer (the map's `steppable` layer, or a geometric
// one), holes closed, a safety margin around dangerous drops, and tiny
// steppable islands removed.

#include "stride/terrain/height_map.h"
#include "stride/terrain/terrain_generator.h"

namespace stride::planner {

struct MapProcessingOptions {
  /// m. Unsteppable regions narrower than this are closed (dilation then
  /// erosion of the steppable layer): rails and cracks a robot steps over.
  double hole_size{0.3};
  /// m. Steppable cells this close to a dangerous drop are removed (erosion).
  double safety_margin{0.3};
  /// m. A drop is dangerous when the ground falls by more than this: smaller
  /// drops and walls (handled by the torso check) get no margin.
  double drop_height{0.3};
  /// m. Steppable patches smaller than this square are removed.
  double min_island{0.1};
  /// Rules of the geometric foothold layer, for maps without `steppable`.
  terrain::SteppableOptions geometric;
  /// @throws InputError naming the bad field.
  void Validate() const;
};

/// Fills the NaN cells of `elevation` in place from the known ones and
/// returns how many it filled; known cells are left as they are. Pull-push
/// (a pyramid of weighted averages, coarse levels filling the finer ones,
/// bilinearly) gives every unknown cell a smooth first guess from its known
/// surroundings at any distance; a few Gauss-Seidel sweeps of Laplace's
/// equation over the unknown cells then make small holes exact on planes and
/// smooth across their borders. Linear in the cells whatever the pattern of
/// unknown cells (scattered or in blocks).
/// @throws InputError if every cell is unknown.
int FillUnknownHeights(terrain::HeightMap::Layer* elevation);

/// The processed map: elevation with unknown cells filled, and layers
/// `foothold` (1 where feet may stand), `unknown` (1 where the input was NaN).
/// @throws InputError if every cell is unknown.
terrain::HeightMap ProcessMap(const terrain::HeightMap& input, const MapProcessingOptions& options);

}  // namespace stride::planner
