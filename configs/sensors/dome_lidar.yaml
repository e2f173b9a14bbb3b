# A hemispherical 32-channel lidar (a RoboSense RS-Bpearl-like dome) for
# `stride scan` and the mapper's tests (mapping/depth_sensor.h). It sees
# overhangs and ceilings, which the down-looking depth cameras miss.
# The values are plausible choices, not a calibration: read each comment.
# Angles in rad; lengths in m; every key is optional (defaults in
# depth_sensor.h); unknown keys are errors.

sensor:
  mount: [-0.25, 0.0, 0.2] # m, each in [-5, 5]; base frame (x forward, y left, z up): on the trunk's rear
                           # top, where ANYmal carries its lidar, clear of the front cameras
  min_range: 0.1           # m, [0, 1000); the Bpearl's blind zone
  max_range: 30.0          # m, (min_range, 1000]; its range on 10 % reflectivity: beyond any 8 m map
  noise:
    stddev: 0.015          # m, [0, 1]; time-of-flight noise is about constant: +-3 cm accuracy taken as 2 sigma
    stddev_per_metre: 0.0  # [0, 0.5]; none grows with the range
    dropout: 0.01          # [0, 1); a return lost with this probability (absorbing or mirror-like surfaces)
  lidar:
    channels: 32           # [1, 1024]; rings, evenly spaced from min to max elevation (2.9 deg apart)
    min_elevation: -0.1745 # rad, [-pi/2, pi/2]; -10 deg: the dome mounted tilted so that its lowest ring
                           # meets level ground ~4 m away from 0.7 m up
    max_elevation: 1.3963  # rad, [min_elevation, pi/2]; +80 deg: 90 deg of dome, the Bpearl's vertical field
    azimuth_steps: 720     # [1, 100000]; rays per ring over 360 deg: 0.5 deg (the sensor's 0.2 deg, subsampled:
                           # 0.5 deg is one 4 cm cell at 4.6 m)
