# One road user at one instant (DESIGN.md 4 and 11).
# Units SI, angles in radians; positions and velocities in frame `map` (the Lanelet2 map projected
# with UtmProjector(Origin(map origin)), x east, y north).

# Agent id: vehicles keep their integer dataset id ("12"), pedestrians/bicycles a "P" id ("P4").
string id
# Agent type: car, truck, bus, motorcycle (vehicles, players of the game), pedestrian, bicycle.
string type
# Time of this state on the data clock (dataset mode: frame_id / 10 s).
builtin_interfaces/Time stamp
# Position of the footprint centre [m].
float64 x
float64 y
# Heading [rad], counter-clockwise from the map x axis.
float64 yaw
# Speed magnitude [m/s], >= 0.
float64 v
# Longitudinal acceleration dv/dt [m/s^2] (smoothed).
float64 a
# Velocity in frame `map` [m/s].
float64 vx
float64 vy
# Footprint length and width [m], both > 0.
float64 length
float64 width
# Task through the intersection: "left-turn", "right-turn", "straight", or "" when unknown
# (a live source may leave it empty; the game builder then uses the lane's successors).
string task
# Lanelet2 ids of the matched route, in driving order; empty when unknown.
int64[] route
# Map-matched lanelet of this state (an element of route) and the arc length of the state's
# projection along that lanelet's centerline [m]; -1 and NaN when unknown. Together with route
# they are the dataset-derived intent (DESIGN.md 4) the game builder's scene uses.
int64 lanelet
float64 lanelet_s
