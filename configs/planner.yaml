# stride planner: the defaults of `stride plan` (paper, "Method"; values from
# ArtPlanner's published parameters). Any key may be left out; an unknown key
# is an error. Lengths in m, times in s, angles in rad.
planner:
  time_budget:              # one query end to end: processing, sampling, cost query, search,
                            # refinement. Sampling stops at 60% of it, the refinement gets the rest
    base: 1.0               # s, (0, 1e6]: a map of up to 64 m^2 (8 m x 8 m)
    per_m2: 0.0013          # s, [0, 1e3]: more per m^2 of map beyond (20 m: 1.44 s, 40 m: 3.0 s)
  max_tilt: 0.6             # rad, [0, 1.5]: poses whose fitted ground plane is steeper (roll or
                            # pitch) are invalid; the robot cannot stand on more than ~34 deg
  map:                      # height-map processing
    hole_size: 0.3          # m, [0, 10]: unsteppable regions narrower than this are closed
                            # (rails and cracks a robot steps over get no margin)
    safety_margin: 0.3      # m, [0, 10]: feet keep this far from dangerous drops
    drop_height: 0.3        # m, [0, 10]: a drop deeper than this is dangerous; walls and
                            # smaller drops get no margin (the torso check handles walls)
    min_island: 0.1         # m, [0, 10]: steppable patches smaller than this square are removed
    virtual_surfaces: true  # sensed maps (`stride map from-cloud`): unobserved cells take their
                            # `virtual_surface` (the sensor rays' upper bound, kept only where it
                            # lies above the sensor: paper, "Virtual Surfaces") instead of inpainting
    unknown_hole_size: 0.1  # m, [0, 10]: holes of unknown cells narrower than this count as known
                            # (filled; footholds where steppable): a depth sensor's gaps of a cell
                            # or two between scan lines. An occluded trench is wider and stays
                            # unknown; 0: no unknown cell is ever a foothold
    margin_around_unknown: true  # feet keep safety_margin from unknown regions too: from a low
                            # sensor a trench or a cliff is often only a hole in the map

  sampling:                 # lazy sampling: vertices checked, edges not
    vertex_density: 60      # [0, 1e6] per m^2: stop at this many valid vertices per m^2 of the
                            # area samples come from (cells a robot could stand on, and unknown
                            # ones), so a large map gets the graph of a small one, many times
                            # over; 0: only max_vertices
    max_vertices: 200000    # [2, 1e7] N: ... and never more valid vertices than this
    max_edges: 3000000      # [1, 1e8] M: ... or this many directed edges (the batch of the
                            # cost query, so it bounds the query time and memory)
    max_time: 2.0           # s, [0.001, 3600] T: ... or after this long
    draws_per_vertex: 20    # [1, 1e4]: draws stop at this many per vertex of the target above
                            # (maps with almost no valid pose; the 8 m map of mixed terrain
                            # in `stride bench plan` needs ~12)
    max_samples: 2000000    # [1, 1e8] ... and there are never more draws than this
    edge_length: 0.5        # m, [0.01, 10]: longest edge (the cost network's training range)
    neighbours: 12          # [1, 1000] k nearest vertices within edge_length get edges
    density_sigma: 0.49     # m, [0.01, 10]: Gaussian of the inverse-density sampling bias
    unknown_share: 0.1      # [0, 1]: at most this share of samples in unknown cells
    heading_bias: 0.75      # [0, 1]: this share of samples faces the goal (give or take
                            # heading_sigma), the rest any way: paths then do not spin
    heading_sigma: 0.3      # rad, [0, 10]
    seed: 0                 # the sampling is deterministic for a seed (while T is not hit)
    threads: 2              # [1, 64] threads of the reachability checks; the graph does not
                            # depend on it (candidates are drawn in batches of a fixed size)

  cost:                     # c = w_time t + w_energy e + w_risk r (t, e normalised by the
    w_time: 1.0             #   dataset maxima, r in [0, 1]); paper: 1, 0, 5
    w_energy: 0.0
    w_risk: 5.0
    risk_threshold: 0.5     # [0, 1]: edges riskier than this are removed

  search:
    start_radius: 0.2       # m: an invalid start snaps to the nearest valid pose this close
    goal_radius: 0.5        # m: same for the goal
    graph: true             # false: no graph; the straight line to the goal, a pose every
                            # sampling.edge_length, refined on the cost and kept when cheaper,
                            # its poses unchecked (the paper's "Motion Cost Planner")

  refinement:               # Ceres: lower the path cost plus smoothness, keep only if valid
    enabled: true
    iterations: 30          # [0, 10000]
    smoothness: 0.05        # 1/m^2, >= 0: weight of the squared second difference of positions
