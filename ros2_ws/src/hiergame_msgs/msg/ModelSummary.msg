# The fit and evaluation of one behaviour model over a dataset (DESIGN.md 10).

# Behaviour model name.
string model
# Mean estimated precision lambda over the games [1/utility] and its standard error.
float64 precision
float64 precision_se
# Log-likelihood and Akaike information criterion of the Gamma-GLM fit on the full data.
float64 loglik
float64 aic
# Number of errors fitted and how many of them were exactly zero.
uint32 n
uint32 zeros
# Held-out log-likelihood over the random 75:25 splits: mean and standard deviation
# (NaN when not computed).
float64 heldout_loglik_mean
float64 heldout_loglik_std
# Pure-strategy manoeuvre expected accuracy in [0, 1] (ties in a solution set broken uniformly;
# S(1) models); NaN if not computed.
float64 accuracy
# Ql1 only: the maximum-likelihood mixture weight alpha in [0, 1]; NaN otherwise.
float64 alpha
