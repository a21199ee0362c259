# One labelled game: the observed manoeuvre of one agent and every model's error delta-u.

# stamp: planning time of the game; frame_id: "map".
std_msgs/Header header
# The game (HierGame.game_id) and the player evaluated (AgentGame.agent_id).
string game_id
int64 agent_id
# The observed manoeuvre a^o (DESIGN.md 9), one of the player's options.
Manoeuvre observed
# True when factors is set.
bool has_factors
# The player's state factors X_i (the regressors of lambda).
StateFactors factors
# One entry per model.
ModelError[] errors
