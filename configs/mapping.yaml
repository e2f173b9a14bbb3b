# The cloud-to-map step of `stride map from-cloud` (mapping/include/stride/mapping/cloud_mapper.h;
# paper, "Height Map Processing"): point clouds with their sensor origins into a 2.5-D height
# map with the layers observed, count, variance, upper_bound and virtual_surface.
# Every key is optional (these are the defaults); unknown keys are errors.

mapping:
  resolution: 0.04         # m per cell, [1e-4, 10]; the planner's 4 cm (paper: 8 m x 8 m at 4 cm); the
                           # command's --resolution replaces it
  max_cells: 16777216      # [1, 1e9]; largest map (rows x cols) sized to the points: 4096^2, 64 MB a
                           # layer, so a far outlier is an error instead of gigabytes

  ceiling_filter:          # the rising ceiling-point filter (paper, "Ceiling Point Filter"): a point
                           # is dropped when its height above the robot exceeds
                           # min(max_height, offset + slope * max(d - dead_zone, 0)), d its horizontal
                           # distance from the robot
    enabled: true          # false: every point may enter the map (--no-ceiling-filter)
    dead_zone: 1.0         # m, [0, 100]; radius around the robot where the threshold is lowest
    slope: 0.3             # m per m, [0, 10]; the threshold's rise beyond the dead zone: 0.3 keeps a
                           # 20 deg incline out to 4 m from a sensor 0.5 m above it
    offset: 0.2            # m, [0, 10]; the threshold in the dead zone: low ceilings close by go
    max_height: 1.0        # m, [0, 100]; the threshold's cap far away, so a distant ceiling goes too
    sensor_height_above_base: 0.0  # m, [-10, 10]; "the robot" is the sensor origin's x, y and its z
                           # minus this; 0 measures the threshold from the sensor itself

  virtual_surfaces:        # paper, "Virtual Surfaces": every ray from the sensor to a point bounds the
                           # ground of the cells it crosses from above (layer upper_bound); unobserved
                           # cells bounded above the sensor's height get layer virtual_surface
    enabled: true          # false: no upper_bound or virtual_surface layer (--no-virtual-surfaces)

  overhang:                # a point more than `tolerance` above its own cell's upper bound lies under
                           # an overhang (a ray passed below it there) and does not enter elevation:
                           # a tunnel's ceiling beyond the filter's reach is not a spike wall
    enabled: true          # false: keep such points (--no-overhang-rule); needs the rays, which are
                           # cast when this or virtual_surfaces is on
    tolerance: 0.1         # m, [0, 10]; sensor noise and ground rising within one cell; smaller also
                           # trims step edges that rays run along
  ceiling_layer: true      # write `ceiling`: the lowest point either filter dropped in each cell, where it
                           # lies above the cell's kept top. The planner's torso check reads it, so a roof
                           # too low to pass under stays an obstacle though the filters take it out of
                           # the ground; false: the filtered points are gone
