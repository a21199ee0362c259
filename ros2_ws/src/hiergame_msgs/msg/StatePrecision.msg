# Fitted precision lambda of one model averaged over the fitted rows at one state-factor level
# (paper tables x_l_table1/2: each factor in isolation).

# Model name as in the registry.
string model
# Factor name (SEGMENT, NEXT_CHANGE, SPEED, PEDESTRIAN, RELEV_VEHICLE) and its level.
string factor
string level
# Mean fitted lambda at this level, and the number of fitted rows there.
float64 precision
uint32 n
