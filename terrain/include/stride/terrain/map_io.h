#pragma once

// Map files (DESIGN.md, "Map file"): .npz with `elevation` (float32,
// rows x cols), `resolution` (float64 scalar), `origin` (float64, 2) and any
// extra layer by name (same shape).

#include <string>

#include "stride/terrain/height_map.h"
#include "stride/terrain/npz.h"

namespace stride::terrain {

/// Writes `map` as .npz (atomically: temporary name, then rename).
/// @throws InputError if the file cannot be written.
void SaveHeightMap(const HeightMap& map, const std::string& path);

/// Reads a map file. Numeric layers of any dtype are converted to float32.
/// @throws InputError naming the file and the field if it is unreadable, not
///         an .npz, lacks elevation/resolution/origin, has a non-positive or
///         non-finite resolution, a non-finite origin, a non-2-D elevation, or
///         a layer whose shape differs from the elevation's.
HeightMap LoadHeightMap(const std::string& path);

/// The map of a map file's arrays (elevation, resolution, origin, layers),
/// with the checks of LoadHeightMap; `source` names them in messages.
HeightMap HeightMapFromArrays(const NpzArrays& arrays, const std::string& source);

}  // namespace stride::terrain
