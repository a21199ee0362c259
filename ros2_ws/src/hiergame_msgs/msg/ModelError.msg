# The error of one behaviour model for one observed manoeuvre (DESIGN.md 8).

# Behaviour model name.
string model
# True when the model has a solution for this agent; otherwise the errors below are NaN.
bool solved
# delta-u = eps_{i,b} = min over solutions a* of [U_b(a*) - U_b(a^o)] >= 0 (utilities).
float64 delta_u
# Ql1 only: the level-0 error used by the mixture (NaN for the other metamodels).
float64 level0_delta_u
