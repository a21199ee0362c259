# One game of the game builder: the same subject, time and players under every sampling scheme
# (S(1), S(1+B), S(1+G)); the solver needs all of them at once to solve the 30 models.

# stamp: planning time of the game (sim time); frame_id: "map".
std_msgs/Header header
# Shared by the schemes (e.g. "DR_USA_Intersection_EP0/t=12.0/subject=7").
string game_id
# One HierGame per sampling scheme, in the order S(1), S(1+B), S(1+G) (those configured).
HierGame[] games
# Relevant vehicles beyond the player cap that were left out of the game (ids).
int64[] left_out
# Manoeuvres of f_{i,1} dropped because no trajectory was feasible: "agent:manoeuvre: reason".
string[] dropped
# Traffic signals of the game (issue 13 D2): false = the frame's own TrafficSignalArray (or an
# unsignalized dataset); true = that message was missing and the game builder (signals_policy
# last_known) used the last signals it received, signals_age seconds older than the game.
bool signals_last_known
float64 signals_age
