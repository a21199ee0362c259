# The state of one traffic-light regulatory element (vehicle or pedestrian head).

# Values of state and next_state.
uint8 GREEN=1
uint8 AMBER=2
uint8 RED=3

# Lanelet2 id of the traffic-light regulatory element, decimal ("2001").
string id
# Current colour: GREEN, AMBER or RED (pedestrian heads: walk, flashing don't walk, don't walk).
uint8 state
# True when a next change is known; then the two fields below are set.
bool has_next_change
# Time from the message stamp to the next change [s], >= 0 (state factor NEXT_CHANGE).
float64 time_to_change
# Colour after the next change: GREEN, AMBER or RED.
uint8 next_state
