# The state factors X_i of one agent (DESIGN.md 4), as the paper's level names.

# SEGMENT: "prep-left-turn", "prep-right-turn", "exec-left-turn", "exec-right-turn", "OTHER LANES".
string segment
# NEXT_CHANGE: "<10-G", "<10-Y/R", ">=10-G", ">=10-Y/R", or "NA" where the data has no signals.
string next_change
# SPEED: "LOW" (<= 8 m/s), "MEDIUM" (8, 14], "HIGH" (> 14 m/s).
string speed
# PEDESTRIAN: a relevant pedestrian is present (Y/N).
bool pedestrian
# RELEV_VEHICLE: number of relevant vehicles, "=0", "<=2" or ">2".
string relev_vehicle
