# Pure-strategy manoeuvre confusion matrix of one predictor (an S(1) model or a baseline).

# Predictor name: a model name, "R(X)" (rule-based) or "BR-prev" (best response to the
# previous step's observed actions).
string predictor
# Row/column labels (observed = rows, predicted = columns), shared by all predictors.
string[] labels
# Counts, row-major: counts[r * len(labels) + c] games observed labels[r], predicted labels[c].
uint32[] counts
