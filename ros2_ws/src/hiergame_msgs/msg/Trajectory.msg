# A planned or observed trajectory: one state per step (5 s horizon at 0.1 s = 51 states).
# All five arrays have the same length; positions in frame `map`.

# Time of each state [s], from the planning time (the game's header stamp): 0, 0.1, ..., 5.
float64[] t
# Position [m].
float64[] x
float64[] y
# Heading [rad], counter-clockwise from the map x axis.
float64[] yaw
# Speed [m/s].
float64[] v
