# One ultrasonic (or other single-beam ranging) measurement with several echoes.
# Like sensor_msgs/Range, but ranges holds every echo the sensor reported, ascending,
# and may be empty (no echo: free up to the field-of-view boundary).

uint8 ULTRASOUND=0
uint8 INFRARED=1

# stamp: time of emission; frame_id: sensor frame, looking along +x
std_msgs/Header header
uint8 radiation_type
# full opening angle of the beam [rad]
float32 field_of_view
# [m]
float32 min_range
# [m]
float32 max_range
# echo distances [m], ascending
float32[] ranges
# echo amplitudes [arbitrary units], empty or one per range
float32[] amplitudes
# transducer membrane radius [m] and frequency [Hz]; 0 when unknown
float32 membrane_radius
float32 frequency
