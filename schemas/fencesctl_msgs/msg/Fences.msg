# A Fences set: free-space polygons and obstacle polylines with attributed vertices,
# stored column-wise (one array per attribute, contours as offsets into the vertex arrays).
# Paper: Kubertschak et al., "Towards a unified architecture for mapping static environments".
#
# Contour k owns vertices contour_offsets[k] .. contour_offsets[k+1]-1; len(contour_offsets) = K+1.
# Polygon rings are open: the closing segment from the last vertex to the first is implied.
# A polygon whose parent_id is another contour's id (not NO_PARENT) is a hole in that polygon.

uint8 LABEL_OBSTACLE=0
uint8 LABEL_FIELD_OF_VIEW=1
uint8 KIND_POLYGON=0
uint8 KIND_POLYLINE=1
uint8 CLASS_FREE_SPACE=0
uint8 CLASS_OBSTACLE=1
int64 NO_PARENT=-1

# stamp: time of validity; frame_id: frame of the vertex coordinates
std_msgs/Header header
# sensor name, or "fused" for sets extracted from a grid
string source
# pose of the sensor in frame_id when the set is one reading: [x_m, y_m, yaw_rad];
# empty when the set has no single viewpoint (fused sets)
float64[] viewpoint
# number of the set in its file, unique per set (the writer counts 0, 1, 2, ...); the Parquet
# tables carry the same value in their set_id column, so a set is joined across files by it
int64 set_id

# per vertex (N entries each)
float64[] x_m
float64[] y_m
float64[] sigma_m
float64[] existence
uint8[] label

# per contour (K entries each, contour_offsets has K+1)
int64[] contour_offsets
uint8[] kind
uint8[] contour_class
int64[] contour_id
int64[] parent_id
