# What the replay node is replaying (published once, transient local, before the first frame):
# the game builder and recorder load the same map and seed S(1+G) with the same tag.

# stamp: sim time of the first frame replayed; frame_id: "map".
std_msgs/Header header
# Dataset name as given ("default", "interaction:DIR[#REC]") and its location-independent tag
# (map file stem and recording id), which seeds the S(1+G) draws.
string source
string tag
# Absolute path of the Lanelet2 .osm map and its projection origin (lat, lon) [deg].
string map_path
float64 origin_lat
float64 origin_lon
# Replayed window [s] and number of frames in it.
float64 start
float64 end
uint32 frames
# True when the dataset has traffic signals: then /hiergame/signals carries one
# TrafficSignalArray per frame, with the frame's stamp, and consumers pair them by stamp.
bool has_signals
