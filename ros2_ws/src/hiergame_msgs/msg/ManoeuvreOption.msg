# One available manoeuvre of an agent with its level-2 actions A_{i,2} = f_{i,2}(a_{i,1}).
# Its trajectory samples travel as one block per state field (issue 11: five arrays per
# manoeuvre instead of one Trajectory message per sample): the state of sample k at step s is
# entry k * n_steps + s of each of t, x, y, yaw and v (positions in frame `map`).

# The manoeuvre.
Manoeuvre manoeuvre
# Number of trajectory samples (at least 1); sample 0 is the S(1) prototype.
uint32 n_samples
# States per trajectory sample: the game's step count (5 s horizon at 0.1 s = 51).
uint32 n_steps
# Time of each state [s], from the planning time (the game's header stamp): 0, 0.1, ..., 5;
# n_samples * n_steps values, sample after sample.
float64[] t
# Position [m]; n_samples * n_steps values, sample after sample.
float64[] x
float64[] y
# Heading [rad], counter-clockwise from the map x axis; n_samples * n_steps values.
float64[] yaw
# Speed [m/s], >= 0; n_samples * n_steps values.
float64[] v
# Per trajectory sample: it enters a relevant pedestrian's crosswalk while that pedestrian has
# the right of way (u_p_inh = -1). n_samples flags.
bool[] pedestrian_conflict
