"""Two runs of the node pipeline record byte-identical bags (issue 13, D8).

Real rclpy nodes over DDS, twice, on a short window of the default scenario, each run into a
bag of the same name (the name is in ``metadata.yaml``): with canonical CDR (zeroed padding)
and the sort on close, the ``.mcap`` files and ``metadata.yaml`` are equal byte for byte.
"""
from __future__ import annotations

import os

from ros_env import require_interfaces

require_interfaces()

from hiergame_msgs_py.mcap_io import bag_info, read_bag  # noqa: E402
from hiergame_planner.harness import run_pipeline  # noqa: E402

DOMAIN = 90 + os.getpid() % 50
MODELS = ("Ql1:MX_S(1)", "QlkR:MX_S(1)")


def test_two_pipeline_runs_give_byte_identical_bags(tmp_path):
    bags = []
    for run in ("first", "second"):
        result = run_pipeline("default", tmp_path / run / "bag", 120.0, 122.0, models=MODELS,
                              domain_id=DOMAIN, params={"report": False})
        assert result.games > 0
        bags.append(result.bag)
    first, second = bags
    counts = {name: t.count for name, t in bag_info(first).topics.items()}
    assert counts["/clock"] > 0 and counts["/hiergame/decisions"] == result.games
    assert [(m.topic, m.log_time_ns) for m in read_bag(first)] == \
        [(m.topic, m.log_time_ns) for m in read_bag(second)]
    for name in ("bag_0.mcap", "metadata.yaml"):
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
