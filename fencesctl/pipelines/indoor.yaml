# Indoor robot (sample_logs/indoor/, ROS 2 bag): rooms, doors, corridors; also suits office LiDAR logs.
version: 1
pose:
  source: auto
  max_gap_s: 0.5
sensors:
  auto: true
  defaults:
    lidar:
      min_object_width_m: 0.1    # chair legs and door frames: free certainty vanishes sooner
      min_no_return_beams: 3     # glass and dark furniture drop single beams
    ultrasonic:
      max_range_m: 3.0           # the robot's sensors are configured for 3 m
grid:
  resolution_m: 0.05
extraction:
  method: refined
outputs:
  foxglove: false          # Foxglove views cost most of the write time on long logs
