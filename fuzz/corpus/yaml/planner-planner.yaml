# stride planner: the defaults of `stride plan` (paper, "Method"; values from
# ArtPlanner's published parameters). Any key may be left out; an unknown key
# is an error. Lengths in m, times in s, angles in rad.
planner:
  max_tilt: 0.6             # rad, [0, 1.5]: poses whose fitted ground plane is steeper (roll or
                            # pitch) are invalid; the robot cannot stand on more than ~34 deg
  map:                      # height-map processing
    hole_size: 0.3          # m, [0, 10]: unsteppable regions narrower than this are closed
                            # (rails and cracks a robot steps over get no margin)
    safety_margin: 0.3      # m, [0, 10]: feet keep this far from dangerous drops
    drop_height: 0.3        # m, [0, 10]: a drop deeper than this is dangerous; walls and
                            # smaller drops get no margin (the torso check handles walls)
    min_island: 0.1         # m, [0, 10]: steppable patches smaller than this square are removed

  sampling:                 # lazy sampling: vertices checked, edges not
    max_vertices: 10000     # [2, 1e7] N: stop at this many valid vertices
    max_edges: 50000        # [1, 1e8] M: ... or this many directed edges (the batch of the
                            # cost query, so it bounds the query time)
    max_time: 2.0           # s, [0.001, 3600] T: ... or after this long
    draws_per_vertex: 20    # [1, 1e4]: draws stop at this many per vertex of the target above
                            # (maps with almost no valid pose; the 8 m map of mixed terrain
                            # in `stride bench plan` needs ~12)
    max_samples: 2000000    # [1, 1e8] ... and there are never more draws than this
    edge_length: 0.5        # m, [0.01, 10]: longest edge (the cost network's training range)
    neighbours: 12          # [1, 1000] k nearest vertices within edge_length get edges
    density_sigma: 0.49     # m, [0.01, 10]: Gaussian of the inverse-density sampling bias
    unknown_share: 0.1      # [0, 1]: at most this share of samples in unknown cells
    seed: 0                 # the sampling is deterministic for a seed (while T is not hit)

  cost:                     # c = w_time t + w_energy e + w_risk r (t, e normalised by the
    w_time: 1.0             #   dataset maxima, r in [0, 1]); paper: 1, 0, 5
    w_energy: 0.0
    w_risk: 5.0
    risk_threshold: 0.5     # [0, 1]: edges riskier than this are removed

  search:
    start_radius: 0.2       # m: an invalid start snaps to the nearest valid pose this close
    goal_radius: 0.5        # m: same for the goal

  refinement:               # Ceres: lower the path cost plus smoothness, keep only if valid
    enabled: true
    iterations: 30          # [0, 10000]
    smoothness: 0.05        # 1/m^2, >= 0: weight of the squared second difference of positions
