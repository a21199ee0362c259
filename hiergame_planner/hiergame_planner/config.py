"""Every parameter of the core, typed, with its documented default (one source of truth).

Defaults follow the paper (experiment section: W = [0.25, 0.5, 0.25], d_g = 100 m) and
DESIGN.md sections 5-8 where the paper leaves a value open.  A ``Config`` loads from YAML
(``Config.from_yaml``), and flattens to dotted names (``Config.flat()``) which is how the ROS
nodes declare them as parameters.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from .spec import CollisionType


@dataclass(frozen=True)
class UtilityConfig:
    """Parameters of the utilities of section "Game Structure: Utilities" (DESIGN.md 7)."""

    #: W = [w_v_inh, w_p_inh, w_v_exc], the aggregation weights of the utility equation.
    weights: tuple[float, float, float] = (0.25, 0.5, 0.25)
    #: d_g [m], the distance that saturates the excitatory utility min(||a||/d_g, 1).
    goal_distance: float = 100.0
    #: d* [m], the safe gap per collision type (location of the erf sigmoid).
    safe_gap_rear_end: float = 2.0
    safe_gap_side: float = 1.0
    safe_gap_angle: float = 3.0
    #: sigma [m], spread of the drivers' safe-gap belief theta ~ N(d*, sigma).
    sigma: float = 1.0
    #: Footprints are covered by ceil(length / width) discs, at least this many.
    min_discs: int = 1

    def safe_gap(self, kind: CollisionType) -> float:
        """d* for a collision type."""
        return {CollisionType.REAR_END: self.safe_gap_rear_end,
                CollisionType.SIDE: self.safe_gap_side,
                CollisionType.ANGLE: self.safe_gap_angle}[kind]

    def __post_init__(self) -> None:
        object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        if len(self.weights) != 3:
            raise ValueError(f"utility.weights needs 3 values, got {self.weights}")
        if self.goal_distance <= 0 or self.sigma <= 0:
            raise ValueError("utility.goal_distance and utility.sigma must be positive")


@dataclass(frozen=True)
class SolverConfig:
    """Parameters of the solution concepts (section "Solution concepts", DESIGN.md 8)."""

    #: Two G1 utilities closer than this are a tie; ties keep every solution (solution sets).
    tie_tolerance: float = 1e-9
    #: lambda used for mixed (quantal) responses until an estimate replaces it.
    precision: float = 10.0
    #: alpha, the level-0 share of the Ql1 mixture (equation ``eqn:ql1_g1``).
    ql1_alpha: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.ql1_alpha <= 1.0:
            raise ValueError(f"solver.ql1_alpha must lie in [0, 1], got {self.ql1_alpha}")
        if self.precision < 0 or self.tie_tolerance < 0:
            raise ValueError("solver.precision and solver.tie_tolerance must be >= 0")


@dataclass(frozen=True)
class HorizonConfig:
    """Planning step and horizon (the paper's Delta t_p = 1 s, Delta t_h = 5 s)."""

    planning_period: float = 1.0
    horizon: float = 5.0
    dt: float = 0.1

    @property
    def n_steps(self) -> int:
        """States per trajectory including t = 0 (51 by default)."""
        return int(round(self.horizon / self.dt)) + 1


@dataclass(frozen=True)
class Config:
    """The whole configuration; sections map onto ROS parameter namespaces."""

    utility: UtilityConfig = field(default_factory=UtilityConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    horizon: HorizonConfig = field(default_factory=HorizonConfig)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, source: str = "<mapping>") -> "Config":
        """Build from nested dicts; unknown sections or keys are errors naming ``source``."""
        data = dict(data or {})
        kwargs = {}
        for f in fields(cls):
            section = data.pop(f.name, None) or {}
            kwargs[f.name] = _build_section(_SECTIONS[f.name], section, f"{source}: {f.name}")
        if data:
            raise ValueError(f"{source}: unknown config sections {sorted(data)}; "
                             f"known: {sorted(_SECTIONS)}")
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Config":
        """Load a YAML file of the same shape as ``to_dict()``; missing keys keep defaults."""
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f"{path}: cannot read config: {exc}") from exc
        if not isinstance(data, dict):
            raise ValueError(f"{path}: top level must be a mapping of sections")
        return cls.from_mapping(data, str(path))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested plain dict (YAML-ready)."""
        return {f.name: _plain(dataclasses.asdict(getattr(self, f.name))) for f in fields(self)}

    def flat(self) -> dict[str, Any]:
        """Dotted-name view, e.g. ``{"utility.sigma": 1.0, ...}`` (the ROS parameter names)."""
        return {f"{sec}.{key}": val for sec, body in self.to_dict().items()
                for key, val in body.items()}

    @classmethod
    def from_flat(cls, flat: Mapping[str, Any]) -> "Config":
        """Inverse of ``flat()``."""
        nested: dict[str, dict[str, Any]] = {}
        for name, value in flat.items():
            sec, _, key = name.partition(".")
            nested.setdefault(sec, {})[key] = value
        return cls.from_mapping(nested, "<flat parameters>")


_SECTIONS = {"utility": UtilityConfig, "solver": SolverConfig, "horizon": HorizonConfig}


def _build_section(kind: type, values: Mapping[str, Any], where: str):
    known = {f.name: f for f in fields(kind)}
    unknown = set(values) - set(known)
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)}; known: {sorted(known)}")
    converted = {}
    for key, value in values.items():
        default = getattr(kind(), key)
        try:
            converted[key] = (tuple(float(v) for v in value) if isinstance(default, tuple)
                              else type(default)(value))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where}.{key}: expected {type(default).__name__}, "
                             f"got {value!r}") from exc
    try:
        return kind(**converted)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from exc


def _plain(body: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in body.items()}


DEFAULT = Config()
