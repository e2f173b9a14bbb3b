# ANYmal C's four depth cameras (front, back, left, right; Intel RealSense
# D435-like) for `stride scan` and the mapper's tests (mapping/depth_sensor.h).
# The values are plausible choices, not a calibration: read each comment.
# Angles in rad; lengths in m; every key is optional (defaults in
# depth_sensor.h); unknown keys are errors.

sensor:
  mount: [0.0, 0.0, 0.1]   # m, each in [-5, 5]; the one origin of every ray, base frame (x forward, y left,
                           # z up): the trunk's top centre. The real cameras sit up to 0.4 m from it; one
                           # origin lets the mapper cast rays back from it (virtual surfaces), at the cost of
                           # footprints shifted by that much, which a 4 cm map test tolerates
  min_range: 0.3           # m, [0, 1000); the D435's minimum depth at 848 x 480 is about 0.28 m
  max_range: 6.0           # m, (min_range, 1000]; beyond ~6 m the D435's stereo error exceeds a map cell many times over
  noise:
    stddev: 0.002          # m, [0, 1]; range noise at any range (stereo matching's sub-pixel floor)
    stddev_per_metre: 0.01 # [0, 0.5]; plus 1 % of the range: the D435's "under 2 % at 2 m" as a linear model
                           # (its true error grows with the square of the range: about right to 3 m, optimistic at 6 m)
    dropout: 0.02          # [0, 1); a return lost with this probability (holes on dark, shiny and grazing surfaces)
  cameras:                 # each: a pinhole grid of width x height rays
    - name: front
      yaw: 0.0             # rad, [-pi, pi]; optical axis about the base's z, CCW from the base's +x
      pitch: 0.5236        # rad, [-pi/2, pi/2], positive down; 30 deg: sees the ground from ~0.3 m to a few m ahead
      horizontal_fov: 1.5184  # rad, (0, 3]; 87 deg, the D435's depth field of view
      vertical_fov: 1.0123    # rad, (0, 3]; 58 deg
      width: 106           # [1, 4096]; 848 / 8: every 8th pixel, about one ray per 4 cm cell at 2 m
      height: 60           # [1, 4096]; 480 / 8
    - name: back
      yaw: 3.14159         # rad; looking backwards, as the front one (ANYmal walks both ways)
      pitch: 0.5236
      horizontal_fov: 1.5184
      vertical_fov: 1.0123
      width: 106
      height: 60
    - name: left
      yaw: 1.5708          # rad; looking to the left ...
      pitch: 0.7854        # rad; ... tilted down 45 deg: the sides matter near the feet, not far away
      horizontal_fov: 1.5184
      vertical_fov: 1.0123
      width: 106
      height: 60
    - name: right
      yaw: -1.5708
      pitch: 0.7854
      horizontal_fov: 1.5184
      vertical_fov: 1.0123
      width: 106
      height: 60
