# Defaults for a standard ROS log: every LaserScan -> lidar model, every ultrasonic Range / MultiEchoRange -> ultrasonic model.
# `fencesctl pipeline show pipelines/default.yaml` prints every other setting with its default.
version: 1
pose:
  source: auto        # auto | tf | odom | pose
  max_gap_s: 0.5      # readings in a longer pose gap are skipped and counted
sensors:
  auto: true
grid:
  resolution_m: 0.1
fusion:
  clamp_min_p: 0.12
  clamp_max_p: 0.97
  hit_p: 0.9                  # one reading on an obstacle of certainty 1 (+2.2 log-odds)
  miss_p: 0.4                 # one reading of free certainty 1: OctoMap's miss (-0.41), weaker than a hit
  repeat_view_distance_m: 0.05  # a sensor that moved less than this (and turned < 1 deg) repeats its view:
  repeat_view_angle_deg: 1.0    # the set is not fused again
extraction:
  method: refined     # paper | refined
  p_free: 0.3
  p_occupied: 0.7
run:
  extract_every_s: null
  parallel: auto      # auto: sensor side (read, models, sensor outputs) in a second process when a core is idle; true/false force; same files
outputs:
  sensor_fences: true
  mcap: true
  parquet: true
  foxglove: true
  png: true
