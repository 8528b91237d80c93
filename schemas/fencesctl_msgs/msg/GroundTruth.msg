# Ground truth of a simulated log (written by `fencesctl simulate`), once, at the end of the log.
#
# header.stamp: the last stamp of the log; header.frame_id: the fixed frame of all coordinates,
# "odom" = the frame the odometry starts in (origin at the true start pose of base_link, x along
# its heading). The truth follows the TRUE trajectory: with odometry drift the estimate of
# odom -> base_link diverges from it, which is what the metrics should reveal.
#
# Polygons are stored column-wise like fencesctl_msgs/Fences: ring r owns vertices
# ring_offsets[r] .. ring_offsets[r+1]-1 (open rings, the closing edge is implied); ring_polygon[r]
# is the polygon it belongs to (outer ring first, exterior counter-clockwise, holes clockwise).

std_msgs/Header header
# scenario name
string world

# obstacles: every solid object, one polygon each (P polygons, R rings, N vertices)
float64[] obstacle_x_m
float64[] obstacle_y_m
int64[] obstacle_ring_offsets
int64[] obstacle_ring_polygon
bool[] obstacle_ring_is_hole
# per obstacle polygon (P entries each): unique name, material (car, dark_car, wall, kerb, ...),
# whether the LiDAR gets a return from it (false: dark) and whether it is below the LiDAR plane
string[] obstacle_names
string[] obstacle_materials
bool[] obstacle_lidar_returns
bool[] obstacle_low

# observable free space: union over the whole drive of the exact, noise-free LiDAR and
# ultrasonic (main lobe) fields of view cut at the first true surface, minus the obstacles
float64[] observable_x_m
float64[] observable_y_m
int64[] observable_ring_offsets
int64[] observable_ring_polygon
bool[] observable_ring_is_hole

# true base_link trajectory in frame_id (M samples)
int64[] trajectory_stamp_ns
float64[] trajectory_x_m
float64[] trajectory_y_m
float64[] trajectory_yaw_rad

# free-form key/value pairs (seed, map_from_odom, simulator parameters)
string[] extra_keys
string[] extra_values
