# Every traffic signal of the map at one instant; empty where the data has no signals.

# stamp: time of the states; frame_id: "map".
std_msgs/Header header
# The signals, sorted by numeric id.
TrafficSignal[] signals
