# One agent's solution under one behaviour model (DESIGN.md 8).

# The player (AgentGame.agent_id).
int64 agent_id
# Number of this player's options (HierGame AgentGame.options): the length of every values array.
uint32 n_options
# The solution manoeuvre set {a*_i}: sorted option indices (empty when no solution exists).
uint32[] solution
# The same set as manoeuvres, for readers without the game.
Manoeuvre[] solution_manoeuvres
# The solution profiles with the model's evaluation U_b of every option.
SolutionProfile[] profiles
# Quantal (logit) mixed response over the options at the decision's precision; empty when no
# solution exists.
float64[] mixed
# True when a solution exists; then chosen_* are set.
bool has_chosen
# Option index and trajectory sample played under the first solution profile.
uint32 chosen_manoeuvre
uint32 chosen_sample
# That trajectory (frame `map`).
Trajectory chosen_trajectory
# Ql1 only (has_level0): mixture weight alpha in [0, 1] of level-0, and the level-0 solution.
bool has_level0
float64 alpha
SolutionProfile[] level0_profiles
