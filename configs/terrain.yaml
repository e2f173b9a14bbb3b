# stride terrain randomizer: the defaults of `stride terrain` and of the
# terrains of data generation. Any key may be left out (it keeps the value
# below); an unknown key is an error.
#
# Units: lengths in m, angles in rad. Every terrain type has a difficulty
# d in [0, 1]; a pair [a, b] marked "ramp" is the value at d = 0 and at
# d = 1, linear in between, so a larger d is always harder. Ranges start from
# legged_gym's terrain.py and go beyond it where robots meet more in the field.
terrain:
  map:
    resolution: 0.04     # m per cell, [0.005, 1]. 4 cm: ArtPlanner's height-map resolution.
    size: [8.0, 8.0]     # m along x and y, each [0.2, 200]. ArtPlanner's 8 m x 8 m planning map.

  # Ground truth for the `steppable` layer (1 steppable, 0 not).
  steppable:
    max_slope: 0.6       # rad (34 deg), [0, pi/2]. Steeper faces are not steppable; ANYmal's
                         # controller walks ~30 deg inclines.
    edge_height: 0.04    # m, >= 0. A height jump above this between neighbouring cells is a
                         # vertical edge: feet slip off edges, so neither side is steppable.
    edge_margin: 0.04    # m, [0, 2]. Cells this close to an edge are not steppable (>= 1 cell).
    deep_depth: 0.3      # m, >= 0. Floors of gaps and pits deeper than this are not steppable:
                         # the drop a leg cannot step down (ArtPlanner's 0.3 m drop rule).

  types:
    flat: {}             # a level plane at z = 0; difficulty has no effect.

    slope:               # a plane, or a pyramid with a flat top (or bottom), up or down
      gradient: [0.05, 0.75]     # ramp, rise over run, [0, 5]. 0.05 = 3 deg; 0.75 = 37 deg, beyond max_slope;
                                 # legged_gym goes to 0.4 (22 deg).
      pyramid_probability: 0.5   # [0, 1]. Share of pyramids; the rest are planes.
      platform: 1.0              # m, [0, 20]. Side of the pyramid's flat top.

    rough:               # fractal value noise, zero mean
      rms: [0.01, 0.25]          # ramp, m, [0, 2]. RMS height; 0.10 m is rocky ground, 0.25 m
                                 # boulders (30% success across it).
      wavelength: 1.6            # m, [0.01, 100]. Longest feature.
      octaves: 5                 # [1, 12]. Each halves the wavelength (5: down to 0.1 m).
      persistence: 0.5           # [0, 1]. Amplitude ratio between octaves (0.5: pink-ish noise).

    steps:               # one straight step across the map, up or down
      height: [0.05, 0.45]       # ramp, m, [0, 5]. ANYmal steps ~0.25 m; 0.45 m is a wall to it
                                 # (success across it: 53% at d = 0.5, 0% at d = 1).

    stairs:              # square flights around a central landing, up or down
      step_height: [0.05, 0.23]  # ramp, m, [0, 1]. legged_gym: 0.05 + 0.18 d.
      tread: [0.35, 0.25]        # ramp, m, [0.05, 5]. Shorter treads are harder.
      max_steps: 8               # [1, 100]. Steps per flight, then level ground.
      platform: 1.0              # m, [0, 20]. Side of the central landing.

    obstacles:           # scattered rotated boxes, raised or sunk
      height: [0.05, 0.60]       # ramp, m, [0, 5]. Tallest box; each is 50-100 % of it.
                                 # legged_gym: 0.05 + 0.2 d; 0.3 m boxes still let half the
                                 # crossings through.
      count: 30                  # [0, 10000] boxes per map.
      size: [0.2, 1.0]           # m, [low, high] side length.
      negative_probability: 0.3  # [0, 1]. Share of boxes sunk into the ground.

    rails:               # railway-like tracks: pairs of thin raised bars
      height: [0.03, 0.40]       # ramp, m, [0, 2]. Bar height; 0.25 m bars stop 62% of crossings.
      width: 0.08                # m, [0.01, 2]. Bar width (a rail head is ~7 cm).
      gauge: [1.0, 1.5]          # m, [low, high]. Distance between a track's bars (standard 1.435).
      tracks: 2                  # [0, 100] tracks per map, each at its own angle.

    gaps:                # parallel trenches across the whole map
      width: [0.05, 0.40]        # ramp, m, [0, 10]. ANYmal's stride crosses ~0.3 m straight on;
                                 # oblique, stopping near a rim and pushed, 0.275 m let 13% of
                                 # crossings through.
      depth: 1.0                 # m, [0, 10]. Deeper than a leg: a foot that misses falls in.
      count: 3                   # [1, 100] trenches.
      spacing: [1.5, 2.5]        # m, [low, high] between trench centres.

    pits:                # rotated rectangular holes
      depth: [0.05, 0.45]        # ramp, m, [0, 10]. 0.35 m let 12% of crossings through.
      count: 8                   # [0, 10000] pits per map.
      size: [0.4, 1.2]           # m, [low, high] side length.

    walls:               # walls across the map, each with a door into a short corridor
      door_width: [1.6, 0.6]     # ramp, m, [0, 20]. Free width; ANYmal's torso box is 0.65 m wide.
      height: 1.0                # m, [0, 20]. Too high to step on or over.
      thickness: 0.2             # m, [0.01, 5].
      count: 3                   # [0, 100] walls.

    stepping_stones:     # square stones on a rotated grid, deep ground between them
      stone_size: [1.0, 0.6]     # ramp, m, [0.02, 20]. legged_gym: 1.5 (1.05 - d); 0.5 m stones
                                 # 0.2 m apart let 2% of crossings through.
      gap: [0.05, 0.18]          # ramp, m, [0, 10] between stones.
      height_jitter: [0.0, 0.08] # ramp, m, [0, 5]. Stones are +- this high at random.
      depth: 1.0                 # m, [0, 10]. Depth of the ground between stones.

    mixed:               # rough ground (half the rough type's rms) plus other types on top
      components: 3              # [0, 8] distinct types among slope, steps, stairs, obstacles,
                                 # rails, gaps, pits, walls.

    overhangs:           # the one type with a `ceiling` layer (the underside of an overhang
                         # above a cell, NaN where open; solid from there up, its top not
                         # modelled). Straight features in parallel strips across the map, in
                         # an order drawn from the seed, on gently rough ground. Each underside
                         # sits its clearance above the highest floor cell beneath it. Walls
                         # are not steppable; the ceiling does not change `steppable`. A seed
                         # alone never draws this type: name it with --type overhangs.
      ground_rms: [0.01, 0.03]   # ramp, m, [0, 1]. RMS of the rough type's noise under everything.
      wall_thickness: 0.2        # m, [0.01, 5]. Tunnel sides, slab walls, the ramp's side walls.
      roof_thickness: 0.2        # m, [0, 20]. Walls' tops stand this far above the underside they carry.
      tunnels:           # a straight tunnel: two walls, a flat roof over the passage, open ends
        count: 1                 # [0, 100] tunnels.
        clearance: [1.2, 0.6]    # ramp, m, [0.05, 20]. Floor to roof. ANYmal C's torso box top is
                                 # 0.645 m standing: at d = 1 it must crouch by >= 5 cm to pass.
        width: [1.6, 1.0]        # ramp, m, [0.05, 20]. Free width; ANYmal C's feet span ~0.75 m.
        length: [2.0, 3.5]       # m, [low, high].
      slabs:             # a wall whose top juts out over the floor on one side: a ledge
        count: 1                 # [0, 100] slabs.
        clearance: [1.0, 0.55]   # ramp, m, [0.05, 20]. Floor to the slab's underside; at d = 1
                                 # ANYmal C must crouch by ~10 cm to walk under it.
        depth: [0.6, 1.2]        # m, [low, high]. How far the slab juts out beyond its wall.
        length: [2.0, 4.0]       # m, [low, high].
      ramps:             # a ramp rising along its length on two side walls, a corridor under it;
                         # the ceiling is the ramp's underside (its top surface is not modelled)
        count: 1                 # [0, 100] ramps.
        low_clearance: [0.8, 0.35]   # ramp, m, [0.05, 20]. Clearance at the low end; at d = 1 it is
                                     # closed to ANYmal C, so the corridor is a dead end there.
        high_clearance: [1.6, 1.0]   # ramp, m, [0.05, 20], >= low_clearance. At the high end.
        width: [1.6, 1.0]        # ramp, m, [0.05, 20]. Free width of the corridor.
        length: [4.0, 6.0]       # m, [low, high].
