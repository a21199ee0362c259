# The solution of one game under one of the 30 behaviour models, for every agent.

# Behaviour model name as in the paper's synopsis table, e.g. "QlkR:BR-R:MX_S(1+B)".
string model
# The game solved (HierGame.game_id).
string game_id
# Precision lambda [1/utility] used for the mixed responses, > 0 (Ql1: of the level-1 part).
float64 precision
# Ql1 only: lambda of the level-0 part of the mixture (eq. eqn:ql1_g1), > 0; NaN: the same as
# precision (and for every other metamodel).
float64 precision_l0
# Solver note, e.g. "no pure Nash equilibrium"; empty otherwise.
string note
# One entry per game agent, in game order.
AgentDecision[] agents
