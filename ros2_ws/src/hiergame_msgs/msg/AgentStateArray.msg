# All agents present at one 10 Hz frame (one message per frame, not per agent: DESIGN.md 3).

# stamp: frame time; frame_id: "map".
std_msgs/Header header
# Dataset frame number (time = frame_number / 10 s); 0 for a live source without frames.
int64 frame_number
# The agents, sorted by id (vehicles by number, then pedestrians by number).
AgentState[] agents
