# An N-player 2-level hierarchical game built for one subject vehicle at one planning step
# (paper section "Game Structure"; DESIGN.md 4-6): level 1 manoeuvres, level 2 trajectories.

# stamp: planning time t; frame_id: "map".
std_msgs/Header header
# Id of the game, shared by its S(1), S(1+B) and S(1+G) versions (the game builder's
# GameMeta.game_id, e.g. "<dataset>/t=12.0/subject=7"); decisions and evaluations refer to it.
string game_id
# Id of this version (hiergame_planner.spec.GameSpec.game_id, e.g. "<game_id>/S(1+B)").
string spec_id
# Dataset tag the game was built from ("" for a live source).
string dataset
# Dataset frame number of the planning time (t = frame_number / 10 s); -1 for a live source.
int64 frame_number
# agent_id of the subject vehicle; it is agents[0].
int64 subject_id
# Trajectory sampling scheme: "S(1)", "S(1+B)" or "S(1+G)".
string sampling
# The players; agents[0] is the subject. Every trajectory has the same number of states.
AgentGame[] agents
# Collision type per player pair; pairs not listed are ANGLE.
CollisionPair[] collisions
