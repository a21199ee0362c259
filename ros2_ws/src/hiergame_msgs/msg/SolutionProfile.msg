# One solution manoeuvre profile of an agent under a behaviour model, with the model's evaluation.

# Manoeuvre index (into that agent's HierGame options) of every agent, in game order: entry i
# is agent i's own choice a*_i, the others its belief a*_-i.
uint32[] profile
# U_b(a_i; profile) for every option a_i of this agent (utilities, dimensionless).
float64[] values
