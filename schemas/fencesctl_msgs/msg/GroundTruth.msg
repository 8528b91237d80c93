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

# where LOW obstacles (kerbs, wheel stops: under the LiDAR plane) could be observed: the part of
# the observable free space covered by sensors that see them (the ultrasonic main lobes), same
# layout; observable_low_given = false (older logs): not computed, low obstacles then count as
# observed wherever the observable region reaches them
bool observable_low_given
float64[] observable_low_x_m
float64[] observable_low_y_m
int64[] observable_low_ring_offsets
int64[] observable_low_ring_polygon
bool[] observable_low_ring_is_hole

# free parking gaps (G entries each): rectangle with centre, yaw (along the row; +y of the gap
# points to the aisle), length along the row and depth from the back line (kerb/wall face) to the
# aisle-side line of the parked cars; kind "parallel" | "perpendicular"; the objects at its start
# (-x) and end (+x) ("" = end of the row) and along its back; share of its area observed
string[] gap_names
string[] gap_kinds
float64[] gap_centre_x_m
float64[] gap_centre_y_m
float64[] gap_yaw_rad
float64[] gap_length_m
float64[] gap_depth_m
string[] gap_start_object
string[] gap_end_object
string[] gap_back_object
float64[] gap_observed_fraction

# drivable corridor along the true path (M samples by arc length s, one lap at most): distance
# along the left / right normal of the heading to the first obstacle (low ones included), NaN
# where none within corridor_max_m
float64 corridor_max_m
float64[] corridor_s_m
float64[] corridor_x_m
float64[] corridor_y_m
float64[] corridor_yaw_rad
float64[] corridor_left_m
float64[] corridor_right_m

# free-form key/value pairs (seed, map_from_odom, simulator parameters)
string[] extra_keys
string[] extra_values
