# Street drive (sample_logs/street.mcap): front LiDAR + 12 ultrasonic sensors, parking-space search.
version: 1
pose:
  source: tf               # odom -> base_link on /tf, sensor mounts on /tf_static
  max_gap_s: 0.2           # odometry at 50 Hz: a longer gap is a dropout
sensors:
  auto: true               # LaserScan -> lidar, MultiEchoRange -> ultrasonic (the Range twins are skipped)
  defaults:
    lidar:
      min_object_width_m: 0.2    # free certainty vanishes where a post could hide between beams
      min_no_return_beams: 3     # shorter no-return runs between hits are dropouts
      no_return_range_m: 5.0     # a beam that returned nothing clears 5 m, with half the certainty
    ultrasonic:
      free_certainty: 0.7        # paper section IV-A
      obstacle_certainty: 1.0    # optimistic, as the paper asks for obstacles (its example: 0.5): the
                                 # arc's certainty already falls with the pressure across the lobe, and
                                 # at 0.5 kerbs seen only by ultrasound stay below p_occupied
      normalisation: db          # dB between the threshold and the level 3 dB above it (1/sqrt(2) of the range)
  visibility:                    # what each sensor sees: the LiDAR plane passes over kerbs
    lidar: {sees: [tall]}
    ultrasonic: {sees: [low, tall], explains_away: true}   # echo arcs scaled by what other readings saw free
grid:
  resolution_m: 0.1
fusion:
  clamp_min_p: 0.12
  clamp_max_p: 0.97
  hit_p: 0.9                     # a free observation is weaker evidence than a hit
  miss_p: 0.4
  explain_away_lag_s: 6.0        # echo arcs wait for the readings of the next 6 s (a bumper seen 4 m ahead at
                                 # walking pace, and the free space beyond the first echoes behind it)
  beyond_echo_lag_s: 2.0         # free space beyond a first echo waits 2 s for the map to confirm its rays
extraction:
  method: refined
  p_free: 0.3
  p_occupied: 0.7
run:
  extract_every_s: 5.0     # a fused map every 5 s of log time, as a parking function would poll it
outputs:
  sensor_fences: true
  foxglove: true
