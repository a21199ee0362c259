# Pure-strategy manoeuvre confusion matrix of one predictor (an S(1) model or a baseline).

# Predictor name: a model name, "R(X)" (rule-based) or "BR-prev" (best response to the
# previous step's observed actions).
string predictor
# Row/column labels (observed = rows, predicted = columns), shared by all predictors.
string[] labels
# Tie-broken counts, row-major: counts[r * len(labels) + c] is the number of games observed
# labels[r], predicted labels[c], where a game whose solution set has several labels spreads 1
# uniformly over its solutions (so counts are fractions; each row sums to its game count).
float64[] counts
