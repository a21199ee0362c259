# The decisions of every requested behaviour model for one game.

# stamp: planning time of the game; frame_id: "map".
std_msgs/Header header
# The game solved (HierGame.game_id).
string game_id
# One decision per model, in the registry's order.
ModelDecision[] decisions
