# Car park loop (sample_logs/car_park.bag): pillars and rows of parked cars, ROS 1 bag.
version: 1
pose:
  source: odom             # nav_msgs/Odometry on /odom; mounts from /tf_static
  max_gap_s: 0.2
sensors:
  auto: true
  defaults:
    lidar:
      min_object_width_m: 0.3    # cars and pillars, nothing thinner than a wheel stop matters here
    ultrasonic:
      obstacle_certainty: 1.0    # optimistic (paper example 0.5): wheel stops are seen by ultrasound only
grid:
  resolution_m: 0.1
extraction:
  method: refined
  min_free_area_m2: 0.5    # drop free specks smaller than half a square metre
outputs:
  sensor_fences: false     # only the fused map: keeps the output small on long loops
