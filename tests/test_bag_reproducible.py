"""Two runs of the node pipeline record byte-identical bags (issue 13, D8).

Real rclpy nodes over DDS, twice, on a short window of the default scenario, each run into a
bag of the same name (the name is in ``metadata.yaml``): with canonical CDR (zeroed padding)
and the sort on close, every reliable message is equal byte for byte and in order, and when
no best-effort visualisation message was dropped (DDS may drop them under load) those arrive
at the same times and ``metadata.yaml`` is equal byte for byte.  The ``.mcap`` files themselves
were equal in most runs but once differed on a clean CI machine, so whole-file equality is not
claimed.
"""
from __future__ import annotations

import os

from ros_env import require_interfaces

require_interfaces()

from hiergame_msgs_py.mcap_io import bag_info, read_bag  # noqa: E402
from hiergame_planner.harness import run_pipeline  # noqa: E402
from hiergame_planner.nodes.common import (TOPIC_AGENT_MARKERS, TOPIC_MARKERS,  # noqa: E402
                                           TOPIC_PLAN_MARKERS)

#: Visualisation topics are best effort (nodes/markers.py): under load DDS may drop some.
BEST_EFFORT = {TOPIC_MARKERS, TOPIC_AGENT_MARKERS, TOPIC_PLAN_MARKERS}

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
    counts = [{name: t.count for name, t in bag_info(b).topics.items()} for b in bags]
    assert counts[0]["/clock"] > 0 and counts[0]["/hiergame/decisions"] == result.games
    reliable = [[(m.topic, m.log_time_ns, bytes(m.data)) for m in read_bag(b)
                 if m.topic not in BEST_EFFORT] for b in bags]
    assert reliable[0] == reliable[1]  # every reliable message, byte for byte, in order
    if counts[0] == counts[1]:  # no best-effort message lost: the same messages at the same times
        effort = [sorted((m.topic, m.log_time_ns) for m in read_bag(b) if m.topic in BEST_EFFORT)
                  for b in bags]
        assert effort[0] == effort[1]
        assert (first / "metadata.yaml").read_bytes() == (second / "metadata.yaml").read_bytes()
