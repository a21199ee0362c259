# One player of a hierarchical game: footprint, available manoeuvres, rule manoeuvre, X_i.

# The player's id (hiergame_planner.spec.AgentSpec.agent_id): the vehicle's AgentState.id as an
# integer.
int64 agent_id
# Task through the intersection: "left-turn", "right-turn", "straight", or "" when unknown.
string task
# Footprint length and width [m], both > 0.
float64 length
float64 width
# Available manoeuvres A_{i,1} (at least one, no duplicates), each with its trajectory samples.
ManoeuvreOption[] options
# Index into options of the rule-following manoeuvre R_i(X_i) (level-0 of QlkR).
uint32 rule
# True when factors is set (the game builder always sets it; a hand-made game may not).
bool has_factors
# State factors X_i of this player.
StateFactors factors
# The scene facts the observed-action labeller needs (observed.LabelContext, DESIGN.md 9), set
# by the game builder at game time so that the recorder can label the player's real future
# track once the horizon has passed. has_label_context is False for a hand-made game.
bool has_label_context
# Task for labelling: "left-turn"/"right-turn" while in a turning segment, else "straight".
string label_task
bool has_lead
# Id of the lead vehicle at game time (its AgentState.id), "" without one: the labeller reads
# its track to tell following the lead from free driving (observed.follows_lead).
string label_lead_id
bool pedestrian_relevant
bool at_red
bool on_entry_lane
# The player's true predicates X_i (hiergame_planner.scene.rules.Pred values, sorted): the
# nearest labeller breaks ties with their priority, the order R_i(X_i) uses.
string[] label_predicates
