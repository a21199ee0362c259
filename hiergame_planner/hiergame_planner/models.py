"""The registry of the 30 behaviour models (the paper's table ``ch:oneshot:all_behaviourmodel_table``).

A behaviour model is a metamodel (Ql0, Ql1, QlkR, PNE-QE) with its G_1 response, a G_2 response
(maxmax MX or maxmin MM; none with a single S(1) sample) and a trajectory sampling scheme.  The
registry is generated from those choices, so it is the one place that knows the 30 names.

Note: the paper's table gives "Prototype trajectory, S(1)" as the sampling of
``QlkR:BR-R:MX_S(1+G)``; its name says S(1+G) and that is what it uses here.
"""
from __future__ import annotations

from dataclasses import dataclass

METAMODELS = ("Ql0", "Ql1", "QlkR", "PNE-QE")
SAMPLINGS = ("S(1)", "S(1+B)", "S(1+G)")
RESPONSES = ("MX", "MM")

_G1_TEXT = {("Ql0", "MX"): "Maxmax", ("Ql0", "MM"): "Maxmin",
            ("Ql1", "MX"): "BR to Maxmax", ("Ql1", "MM"): "BR to Maxmin",
            ("QlkR", "BR-R"): "BR to traffic rule", ("PNE-QE", None): "Pure strategy NE"}
_G2_TEXT = {"MX": "Maxmax", "MM": "Maxmin", None: "NA"}
_SAMPLING_TEXT = {"S(1)": "Prototype trajectory, S(1)", "S(1+B)": "Bounds, S(1+B)",
                  "S(1+G)": "Truncated Gaussian, S(1+G)"}


@dataclass(frozen=True, order=True)
class BehaviourModel:
    """One of the 30 models: metamodel, G_1 response, G_2 response, sampling scheme.

    ``g1`` is the level-0 response (MX/MM) for Ql0 and Ql1, ``"BR-R"`` for QlkR and ``None``
    for PNE-QE; ``g2`` is ``None`` exactly for S(1).
    """

    name: str
    metamodel: str
    g1: str | None
    g2: str | None
    sampling: str

    @property
    def g2_for_solving(self) -> str:
        """The response used to solve G_2 (with one sample both give the same result)."""
        return self.g2 or "MX"

    def describe(self) -> dict[str, str]:
        """The model's row of the synopsis table."""
        return {"model": self.name, "metamodel": self.metamodel,
                "G1": _G1_TEXT[(self.metamodel, self.g1)], "G2": _G2_TEXT[self.g2],
                "sampling": _SAMPLING_TEXT[self.sampling]}


def model_name(metamodel: str, g1: str | None, g2: str | None, sampling: str) -> str:
    """The paper's naming: metamodel, G_1 : G_2 responses, then the sampling scheme."""
    if sampling == "S(1)":
        head = {"PNE-QE": "PNE-QE", "QlkR": "QlkR:MX"}.get(metamodel, f"{metamodel}:{g1}")
        return f"{head}_S(1)"
    middle = {"PNE-QE": "", "QlkR": ":BR-R"}.get(metamodel, f":{g1}")
    return f"{metamodel}{middle}:{g2}_{sampling}"


def _enumerate() -> tuple[BehaviourModel, ...]:
    models = []
    g1_options = {"Ql0": RESPONSES, "Ql1": RESPONSES, "QlkR": ("BR-R",), "PNE-QE": (None,)}
    for meta in METAMODELS:
        for g1 in g1_options[meta]:
            for sampling in SAMPLINGS:
                for g2 in (None,) if sampling == "S(1)" else RESPONSES:
                    models.append(BehaviourModel(model_name(meta, g1, g2, sampling),
                                                 meta, g1, g2, sampling))
    return tuple(sorted(models))


#: The 30 behaviour models, in the order of the paper's synopsis table.
MODELS: tuple[BehaviourModel, ...] = _enumerate()
BY_NAME: dict[str, BehaviourModel] = {m.name: m for m in MODELS}
#: The five S(1) models (the paper's pure-strategy accuracy comparison).
S1_MODELS: tuple[BehaviourModel, ...] = tuple(m for m in MODELS if m.sampling == "S(1)")


def get(name: str) -> BehaviourModel:
    """Look a model up by its paper name; the error lists close names."""
    try:
        return BY_NAME[name]
    except KeyError:
        close = [n for n in BY_NAME if n.split("_")[0] == name.split("_")[0]] or list(BY_NAME)
        raise KeyError(f"unknown behaviour model {name!r}; e.g. {close[:6]}") from None
