# A level-1 action a_{i,1}: one of the nine manoeuvres of the paper's table tab:l1_manvs in a mode.
# The constant names are the names of hiergame_planner.spec.ManoeuvreKind / Mode.

# Values of kind: wait-for-oncoming, proceed-turn, track-speed, follow-lead, decelerate-to-stop,
# wait-for-lead-to-cross, follow-lead-into-intersection, wait-on-red, wait-for-pedestrian.
uint8 WAIT_FOR_ONCOMING=1
uint8 PROCEED_TURN=2
uint8 TRACK_SPEED=3
uint8 FOLLOW_LEAD=4
uint8 DECELERATE_TO_STOP=5
uint8 WAIT_FOR_LEAD_TO_CROSS=6
uint8 FOLLOW_LEAD_INTO_INTERSECTION=7
uint8 WAIT_ON_RED=8
uint8 WAIT_FOR_PEDESTRIAN=9

# Values of mode.
uint8 NORMAL=0
uint8 AGGRESSIVE=1

# Manoeuvre kind, one of the nine constants above (0 is unset and invalid).
uint8 kind
# Mode: NORMAL, or AGGRESSIVE (trajectories reach |a| >= 2 m/s^2).
uint8 mode
