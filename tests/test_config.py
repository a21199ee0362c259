"""The typed configuration: defaults from the paper, YAML, flat (ROS parameter) names."""
from __future__ import annotations

import pytest

from hiergame_planner.config import Config
from hiergame_planner.spec import CollisionType


def test_defaults_are_the_papers():
    cfg = Config()
    assert cfg.utility.weights == (0.25, 0.5, 0.25)
    assert cfg.utility.goal_distance == 100.0
    assert [cfg.utility.safe_gap(k) for k in CollisionType] == [2.0, 1.0, 3.0]
    assert cfg.horizon.n_steps == 51


def test_yaml_round_trip_and_partial_files(tmp_path):
    path = tmp_path / "cfg.yaml"
    path.write_text("utility:\n  sigma: 0.5\n  weights: [0.3, 0.4, 0.3]\nsolver:\n  precision: 3\n")
    cfg = Config.from_yaml(path)
    assert cfg.utility.sigma == 0.5 and cfg.utility.weights == (0.3, 0.4, 0.3)
    assert cfg.solver.precision == 3.0 and cfg.solver.ql1_alpha == 0.5
    assert Config.from_flat(cfg.flat()) == cfg
    assert cfg.flat()["utility.sigma"] == 0.5


@pytest.mark.parametrize("text,message", [
    ("nonsense: {}\n", "unknown config sections"),
    ("utility:\n  sigmaa: 1\n", "unknown keys"),
    ("utility:\n  sigma: abc\n", r"utility.sigma: expected float"),
    ("solver:\n  ql1_alpha: 2\n", r"ql1_alpha must lie in \[0, 1\]"),
    ("- 1\n- 2\n", "top level must be a mapping"),
    ("utility: [\n", "cannot read config"),
])
def test_bad_config_files_name_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        Config.from_yaml(path)
    assert str(path) in str(err.value)
