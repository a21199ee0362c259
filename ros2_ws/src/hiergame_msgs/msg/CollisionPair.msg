# The collision type of one pair of players; it fixes the safe gap d* of u_v_inh (DESIGN.md 7).

# Values of type.
uint8 REAR_END=1
uint8 SIDE=2
uint8 ANGLE=3

# Indices into HierGame.agents, first < second.
uint32 first
uint32 second
# Collision type: REAR_END (d* = 2 m), SIDE (1 m) or ANGLE (3 m).
uint8 type
