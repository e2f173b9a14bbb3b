#pragma once

// Height-map processing before planning (paper, "Height Map Processing"):
// virtual surfaces where a sensed map has them, unknown cells filled
// (FillUnknownHeights; the cost network's map pass needs a full map), a
// foothold layer (the map's `steppable` layer, or a geometric one), holes
// closed, a safety margin around dangerous drops, and tiny steppable islands
// removed.
//
// Unknown cells (NaN elevation) are filled for the cost network and the torso
// check. They are never footholds, except in holes narrower than
// unknown_hole_size, which are closed. A sensed map (mapping/cloud_mapper.h)
// may carry `virtual_surface`: for unobserved cells, the height below which
// the sensor's rays prove the ground lies, kept by the mapper only where it is
// above the sensor. Such a cell takes that height and counts as known (it may
// be a foothold): on an incline going up, the rays bound the occluded slope
// closely, and planning reaches farther (paper, "Virtual Surfaces Analysis").
// Below sensor height a cliff's bound looks like a gentle slope, which is why
// the mapper keeps none there.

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
  /// Use a sensed map's `virtual_surface` layer for its unknown cells (see above).
  bool virtual_surfaces{true};
  /// Steppable cells within safety_margin of an unknown region (beyond the
  /// small holes) are removed as near a drop: a trench or a cliff seen from a
  /// low sensor is often only a hole in the map (paper, "Safety Threshold").
  bool margin_around_unknown{true};
  /// m. Holes of unknown cells narrower than this (a closing with a disc of
  /// this diameter, in whole cells) count as known: filled, and footholds
  /// where the filled surface is steppable. A depth sensor leaves gaps of a
  /// cell or two between its scan lines a few metres out; an occluded trench
  /// is wider, and stays unknown. 0: no unknown cell is ever a foothold.
  double unknown_hole_size{0.1};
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

/// The map at another `resolution` (m per cell), covering the same extent
/// (rows x resolution as close as whole cells allow to the input's), NaN-aware:
/// each cell is the weighted mean of the known input cells under a tent
/// filter as wide as the coarser of the two cells (bilinear when refining, an
/// area average when coarsening), NaN where none is known. Every layer is
/// resampled so: a layer of 0s and 1s only (steppable, forbidden) stays
/// one, 1 where at least half the weight is 1; `ceiling` takes the lowest
/// underside of the input cells that overlap the cell (an overhang is never
/// raised by resampling).
/// @throws InputError if `resolution` is not a number > 0.
terrain::HeightMap ResampleMap(const terrain::HeightMap& input, double resolution);

/// The processed map: elevation with unknown cells filled, and layers
/// `foothold` (1 where feet may stand), `unknown` (1 where the height stayed
/// unknown, outside the small holes, and was filled), `virtual` (1 where a
/// virtual surface gave it).
/// @throws InputError if every cell is unknown.
terrain::HeightMap ProcessMap(const terrain::HeightMap& input, const MapProcessingOptions& options);

}  // namespace stride::planner
