# One available manoeuvre of an agent with its level-2 actions A_{i,2} = f_{i,2}(a_{i,1}).

# The manoeuvre.
Manoeuvre manoeuvre
# Its trajectory samples; sample 0 is the S(1) prototype. All have the game's step count.
Trajectory[] trajectories
# Per trajectory: it enters a relevant pedestrian's crosswalk while that pedestrian has the right
# of way (u_p_inh = -1). Same length as trajectories.
bool[] pedestrian_conflict
