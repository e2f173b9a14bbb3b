#pragma once

// Random terrains for data generation and planning tests.
//
// Each type is driven by a difficulty d in [0, 1] that makes it monotonically
// harder: every parameter that sets how hard a terrain is (a step's height, a
// slope's gradient, a gap's width, a door's width, ...) is a Ramp, linear in
// d between its value at d = 0 and at d = 1. Layout draws (positions,
// orientations, up or down) come from a stream seeded by (seed, type) and are
// drawn in the same order whatever d is, so the same seed at a higher d gives
// the same layout, only harder. Parameter ranges start from legged_gym's
// terrain.py (stairs 0.05 + 0.18 d m, slope gradient 0.4 d, obstacles
// 0.05 + 0.2 d m) and go beyond it where robots meet more in the field.
//
// Every map carries a ground-truth `steppable` layer (1 steppable, 0 not):
// see ComputeSteppable. It describes the ground alone.
//
// Maps of the `overhangs` type also carry a `ceiling` layer: per cell, the
// height (m, map frame) of the underside of an overhang above that cell, NaN
// where the cell is open to the sky; the overhang is solid from there upward
// over the whole cell square (its top is not modelled). Where finite, the
// ceiling lies above the elevation. No other type has a `ceiling` layer.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "stride/terrain/height_map.h"

namespace stride {
class Config;
}

namespace stride::terrain {

enum class TerrainType {
  kFlat,
  kSlope,
  kRough,
  kSteps,
  kStairs,
  kObstacles,
  kRails,
  kGaps,
  kPits,
  kWalls,
  kSteppingStones,
  kMixed,
  /// Tunnels, overhanging slabs and a corridor under a ramp: the one type with
  /// a `ceiling` layer. Last, so every other type keeps its id and its bytes.
  kOverhangs,
};

/// Every type, in a fixed order (the order of the gallery and of type ids).
const std::vector<TerrainType>& AllTerrainTypes();
/// The types without overhangs (no `ceiling` layer), in the same order: every
/// type but `overhangs`. ChooseTerrain draws from these.
const std::vector<TerrainType>& GroundTerrainTypes();
/// "flat", "slope", ..., "stepping_stones", "mixed", "overhangs".
const char* TerrainTypeName(TerrainType type);
/// The type of a name, or nullopt.
std::optional<TerrainType> ParseTerrainType(const std::string& name);
/// "flat, slope, ..." for messages and --help.
std::string TerrainTypeList();
/// Types from a comma-separated list of names ("rough,stairs").
/// @throws InputError naming `what` (e.g. "--types") and the unknown name.
std::vector<TerrainType> ParseTerrainTypes(const std::string& list, const std::string& what);

/// A parameter linear in difficulty: at0 at d = 0, at1 at d = 1.
struct Ramp {
  double at0{0.0};
  double at1{0.0};
  double At(double d) const { return at0 + (at1 - at0) * d; }
};

/// Rules of the ground-truth `steppable` layer.
struct SteppableOptions {
  /// rad. A cell whose surface is steeper than this is not steppable.
  double max_slope{0.6};
  /// m. A height jump larger than this between 4-neighbour cells is a vertical edge.
  double edge_height{0.04};
  /// m. Cells this close to a vertical edge are not steppable (at least one cell).
  double edge_margin{0.04};
  /// m. The floor of a gap or pit deeper than this is not steppable.
  double deep_depth{0.3};
};

struct TerrainOptions {
  /// m per cell.
  double resolution{0.04};
  /// m along x and y.
  std::array<double, 2> size{8.0, 8.0};

  SteppableOptions steppable;

  struct Slope {
    Ramp gradient{0.05, 0.75};        ///< rise over run (0.75 ~ 37 deg)
    double pyramid_probability{0.5};  ///< else a plane
    double platform{1.0};             ///< m, side of the pyramid's flat top
  } slope;
  struct Rough {
    Ramp rms{0.01, 0.25};     ///< m, RMS height of the fractal noise
    double wavelength{1.6};   ///< m, longest feature
    int octaves{5};           ///< each halves the wavelength
    double persistence{0.5};  ///< amplitude ratio between octaves
  } rough;
  struct Steps {
    Ramp height{0.05, 0.45};  ///< m, one step, up or down
  } steps;
  struct Stairs {
    Ramp step_height{0.05, 0.23};  ///< m, riser
    Ramp tread{0.35, 0.25};        ///< m, going
    int max_steps{8};              ///< steps per flight
    double platform{1.0};          ///< m, side of the central landing
  } stairs;
  struct Obstacles {
    Ramp height{0.05, 0.60};               ///< m, tallest box (others 50-100% of it)
    int count{30};                         ///< boxes per map
    std::array<double, 2> size{0.2, 1.0};  ///< m, side range
    double negative_probability{0.3};      ///< share of boxes sunk into the ground
  } obstacles;
  struct Rails {
    Ramp height{0.03, 0.40};                ///< m, bar height
    double width{0.08};                     ///< m, bar width
    std::array<double, 2> gauge{1.0, 1.5};  ///< m, distance between a track's two bars
    int tracks{2};                          ///< tracks per map
  } rails;
  struct Gaps {
    Ramp width{0.05, 0.40};                   ///< m, trench width
    double depth{1.0};                        ///< m
    int count{3};                             ///< parallel trenches
    std::array<double, 2> spacing{1.5, 2.5};  ///< m, between trench centres
  } gaps;
  struct Pits {
    Ramp depth{0.05, 0.45};                ///< m
    int count{8};                          ///< pits per map
    std::array<double, 2> size{0.4, 1.2};  ///< m, side range
  } pits;
  struct Walls {
    Ramp door_width{1.6, 0.6};  ///< m, free width of each door or corridor
    double height{1.0};         ///< m
    double thickness{0.2};      ///< m
    int count{3};               ///< walls across the map, each with one door
  } walls;
  struct SteppingStones {
    Ramp stone_size{1.0, 0.6};      ///< m, side of a stone
    Ramp gap{0.05, 0.18};           ///< m, between stones
    Ramp height_jitter{0.0, 0.08};  ///< m, random stone height range (+-)
    double depth{1.0};              ///< m, the ground between stones
  } stepping_stones;
  struct Mixed {
    int components{3};  ///< feature types added on rough ground
  } mixed;
  /// Straight features in parallel strips across the map (one strip each, in
  /// an order drawn from the seed), on gently rough ground. Each underside sits
  /// `clearance` above the highest floor cell beneath it, so the least
  /// clearance under it is exactly that value. Walls rise `roof_thickness`
  /// above the underside they carry and are not steppable.
  struct Overhangs {
    Ramp ground_rms{0.01, 0.03};  ///< m, RMS of the rough type's noise, the ground under all
    double wall_thickness{0.2};   ///< m, every wall (tunnel sides, slab walls, ramp sides)
    double roof_thickness{0.2};   ///< m, walls' tops above the underside they carry
    /// A straight tunnel: two walls and a flat roof over the passage between them.
    struct Tunnels {
      int count{1};
      /// m, floor to roof. ANYmal C standing reaches 0.645 m (torso box top):
      /// at d = 1 (0.6 m) it must crouch by at least 5 cm to pass.
      Ramp clearance{1.2, 0.6};
      Ramp width{1.6, 1.0};                    ///< m, free width between the walls
      std::array<double, 2> length{2.0, 3.5};  ///< m, [low, high], open at both ends
    } tunnels;
    /// A wall whose top juts out over the floor on one side: a ledge to walk under.
    struct Slabs {
      int count{1};
      /// m, floor to the slab's underside; at d = 1 (0.55 m) ANYmal C must
      /// crouch by about 10 cm to walk under it.
      Ramp clearance{1.0, 0.55};
      std::array<double, 2> depth{0.6, 1.2};   ///< m, [low, high] overhang beyond the wall
      std::array<double, 2> length{2.0, 4.0};  ///< m, [low, high]
    } slabs;
    /// A ramp rising along its length, carried by two side walls, and the
    /// corridor beneath it: the ceiling is the ramp's underside, rising
    /// linearly from the low end's clearance to the high end's. The ramp's top
    /// surface is not modelled (nothing can walk on it in the map).
    struct Ramps {
      int count{1};
      /// m, clearance at the low end; at d = 1 (0.35 m) the low end is closed
      /// to ANYmal C even crouched, so the corridor is a dead end from there.
      Ramp low_clearance{0.8, 0.35};
      Ramp high_clearance{1.6, 1.0};           ///< m, clearance at the high end
      Ramp width{1.6, 1.0};                    ///< m, free width of the corridor
      std::array<double, 2> length{4.0, 6.0};  ///< m, [low, high]
    } ramps;
  } overhangs;

  /// Reads a `terrain` section; keys absent keep their defaults.
  /// @throws InputError on unknown keys, wrong types, values out of range.
  static TerrainOptions FromConfig(const Config& terrain_section);
  /// Loads the `terrain` section of a YAML file.
  static TerrainOptions LoadFile(const std::string& path);
  /// @throws InputError naming the field if a value is out of range.
  void Validate() const;
};

/// Generates one terrain. Deterministic in (options, type, difficulty, seed).
/// The map is centred on the origin of the map frame and has `steppable`;
/// an `overhangs` map also has `ceiling`.
/// @throws InputError if difficulty is outside [0, 1] or not finite.
HeightMap GenerateTerrain(const TerrainOptions& options, TerrainType type, double difficulty,
                          std::uint64_t seed);

/// The type and difficulty of one terrain query (`stride terrain`, the Python
/// `stride.terrain`).
struct TerrainChoice {
  TerrainType type{TerrainType::kFlat};
  double difficulty{0.0};
};
/// `type` by name and `difficulty` as given; an empty `type` or a NaN
/// `difficulty` is drawn from the seed instead, so a seed alone names a terrain.
/// A drawn type is one of GroundTerrainTypes(), so a seed names the same
/// terrain as before `overhangs` existed; `overhangs` is chosen by name only.
/// @throws InputError naming `type` if the name is unknown, or `difficulty` if
///         it is not in [0, 1].
TerrainChoice ChooseTerrain(const std::string& type, double difficulty, std::uint64_t seed);

/// The `steppable` layer of a map: 0 where the surface is steeper than
/// max_slope, within edge_margin of a vertical edge (a 4-neighbour height
/// jump above edge_height), unknown (NaN), or marked in `forbidden` (non-zero:
/// floors of deep gaps and pits, wall tops); 1 elsewhere.
/// @throws InputError if `forbidden` is not the map's shape.
HeightMap::Layer ComputeSteppable(const HeightMap& map, const SteppableOptions& options,
                                  const HeightMap::Layer* forbidden = nullptr);

}  // namespace stride::terrain
