"""Parameters of estimation and evaluation (DESIGN.md 10), in one frozen dataclass.

Every default is documented on its field; ``EstimationConfig`` is the one place where the
estimation's choices live (zero policy, splits, test fraction, seeds, which agents enter).
"""
from __future__ import annotations

from dataclasses import dataclass

#: The five categorical state factors X_i, the regressors of the lambda GLM (DESIGN.md 4, 10),
#: in the order of the paper's tables ``tab:x_l_table1/2``.
FACTORS = ("SEGMENT", "NEXT_CHANGE", "SPEED", "PEDESTRIAN", "RELEV_VEHICLE")

#: Zero policies for exact-zero errors (DESIGN.md 10: about a third of the errors are 0, and
#: the Gamma/exponential likelihood needs eps > 0).
ZERO_POLICIES = ("replace_uniform", "epsilon", "drop")

#: Ql1 estimation methods: ``paper`` = the paper's two steps (lambda_0 and lambda_1 from their
#: own GLMs on all rows, then alpha by 1-D maximum likelihood); ``em`` = the joint maximum
#: likelihood of the mixture by expectation-maximisation (weighted GLMs), started at ``paper``.
QL1_METHODS = ("paper", "em")

#: Solvers of the lambda GLM (``precision``): ``statsmodels`` (sm.GLM IRLS) and ``newton``
#: (the same maximum likelihood estimate by Newton's method on the concave log-likelihood).
GLM_SOLVERS = ("statsmodels", "newton")

#: Headline lambda of a model (``lambda.csv``'s ``lambda``/``se``): ``mle`` = the maximum
#: likelihood exponential rate over all its rows (intercept-only fit, lambda = n / sum eps,
#: SE = lambda / sqrt(n)); ``pooled`` = the authors' recipe, the mean over its rows of the
#: factor GLM's fitted lambda-hat_i (fragile: a rare all-zero state cell dominates it).
HEADLINES = ("mle", "pooled")


class EstimationError(ValueError):
    """Bad input to estimation: names the model, game or column that is wrong."""


@dataclass(frozen=True)
class EstimationConfig:
    """Estimation and evaluation parameters with their defaults.

    Zero policy (``zero_policy``):
      * ``replace_uniform`` (default, the original analysis): errors <= ``zero_tolerance`` are
        replaced by uniform(``zero_low``, ``zero_high``) draws from a generator seeded with
        (``seed``, model name, column), so every run and every split sees the same values;
      * ``epsilon``: such errors are set to ``zero_low`` (a floor);
      * ``drop``: such rows are left out of the fit (and of the held-out sums).
    Every fit reports how many zeros it found, whatever the policy.

    Held-out evaluation: ``splits`` seeded random splits of the *games* (all rows of a game go
    to the same side) with ``test_fraction`` of them in the test set; split k uses
    ``numpy.random.default_rng([seed, k])``.  Test rows whose factor level was not seen in
    training cannot be predicted and are dropped from that split's sum (counted); a predicted
    lambda <= 0 (the inverse link extrapolating outside the training cells) is replaced by
    ``lambda_floor`` (counted), a heavy but finite penalty.

    ``subjects_only`` (default True): only agent 0, the subject from whose perspective the game
    was built, enters estimation (the paper: lambda is a function of the state "of the agent
    from whose perspective the game is initiated"); False uses every observed agent.
    """

    #: Number of random train/test splits of the held-out evaluation (paper: 30).
    splits: int = 30
    #: Fraction of games in each test set (paper: 75:25).
    test_fraction: float = 0.25
    #: Seed of the splits and of the zero replacement draws.
    seed: int = 0
    #: One of ``ZERO_POLICIES``.
    zero_policy: str = "replace_uniform"
    #: Errors at or below this are "zero" (regrets of tied utilities can be 1e-17, not 0).
    zero_tolerance: float = 1e-12
    #: Bounds of the uniform replacement draws (the original analysis: 1e-9, 1e-7); the
    #: ``epsilon`` policy uses ``zero_low``.
    zero_low: float = 1e-9
    zero_high: float = 1e-7
    #: Errors below -negative_tolerance are a solver bug and raise ``EstimationError``.
    negative_tolerance: float = 1e-9
    #: Only the subject (agent 0) of each game enters estimation.
    subjects_only: bool = True
    #: One of ``QL1_METHODS``.
    ql1_method: str = "paper"
    #: EM stops when the mixture log-likelihood improves by less than this (absolute).
    em_tolerance: float = 1e-8
    #: EM iteration cap.
    em_max_iter: int = 200
    #: Bounded 1-D search tolerance for alpha.
    alpha_tolerance: float = 1e-8
    #: Substitute for predicted lambda <= 0 in held-out sums.
    lambda_floor: float = 1e-6
    #: IRLS / Newton iteration cap of the GLM fits.
    glm_max_iter: int = 100
    #: Solver of the held-out refits (``GLM_SOLVERS``); full-data fits always use statsmodels.
    heldout_solver: str = "newton"
    #: Dunn's test p-value adjustment: ``holm`` or ``bonferroni``.
    dunn_adjust: str = "holm"
    #: Significance level used in report wording.
    alpha_level: float = 0.05
    #: One of ``HEADLINES`` (DESIGN.md 10: the intercept-only maximum likelihood by default).
    headline: str = "mle"
    #: A state-factor level with fewer usable rows than this (per model and error column) is
    #: merged into the factor's most frequent level before the factor GLM is fitted, so that
    #: no rare cell gets its own coefficient (``precision.merge_rare_levels``); 1 disables.
    min_cell_rows: int = 10

    def __post_init__(self) -> None:
        if self.zero_policy not in ZERO_POLICIES:
            raise EstimationError(f"zero_policy must be one of {ZERO_POLICIES}, "
                                  f"got {self.zero_policy!r}")
        if self.ql1_method not in QL1_METHODS:
            raise EstimationError(f"ql1_method must be one of {QL1_METHODS}, "
                                  f"got {self.ql1_method!r}")
        if self.headline not in HEADLINES:
            raise EstimationError(f"headline must be one of {HEADLINES}, got {self.headline!r}")
        if self.min_cell_rows < 1:
            raise EstimationError(f"min_cell_rows must be >= 1, got {self.min_cell_rows}")
        if self.heldout_solver not in GLM_SOLVERS:
            raise EstimationError(f"heldout_solver must be one of {GLM_SOLVERS}, "
                                  f"got {self.heldout_solver!r}")
        if self.dunn_adjust not in ("holm", "bonferroni"):
            raise EstimationError(f"dunn_adjust must be 'holm' or 'bonferroni', "
                                  f"got {self.dunn_adjust!r}")
        if not 0.0 < self.test_fraction < 1.0:
            raise EstimationError(f"test_fraction must lie in (0, 1), got {self.test_fraction}")
        if self.splits < 0:
            raise EstimationError(f"splits must be >= 0, got {self.splits}")
        if not 0.0 < self.zero_low < self.zero_high:
            raise EstimationError(f"need 0 < zero_low < zero_high, got {self.zero_low}, "
                                  f"{self.zero_high}")
        if self.zero_tolerance < 0 or self.negative_tolerance < 0:
            raise EstimationError("zero_tolerance and negative_tolerance must be >= 0")
        if self.lambda_floor <= 0:
            raise EstimationError(f"lambda_floor must be > 0, got {self.lambda_floor}")
        if self.glm_max_iter < 1 or self.em_max_iter < 1:
            raise EstimationError("glm_max_iter and em_max_iter must be >= 1")
