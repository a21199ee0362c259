"""The harness's bag does not depend on its number of worker processes (issue 11).

Real rclpy nodes over DDS on a short window of the default scenario, run lock-step inline
(``workers=0``) and pipelined with the builder in a worker process and one or two solver
worker processes (``workers=1``, ``2``; the replay running ahead of the recorder; the workers
hand back CDR bytes, which the nodes publish as they are): the bags are equal byte for byte
-- the ``.mcap`` file and its ``metadata.yaml`` -- and so are the recorded evaluations and
results.  The ego's plans are in the bag: an ``AgentDecision`` is one of the messages that
``serialize_message`` returns with unused bytes after it.
"""
from __future__ import annotations

import os
import re

from ros_env import require_interfaces

require_interfaces()

from foxglove_client import LiveClient, free_port  # noqa: E402
from hiergame_msgs_py.mcap_io import bag_info  # noqa: E402
from hiergame_planner.harness import run_pipeline  # noqa: E402

DOMAIN = 60 + os.getpid() % 30
MODELS = ("Ql1:MX_S(1)", "QlkR:BR-R:MX_S(1+B)", "PNE-QE:MM_S(1+G)")



def test_workers_do_not_change_the_bag(tmp_path):
    """With two workers the Foxglove live view is on too, its client connected but never
    reading: the pipelined run does not wait for it, and the bag is the same."""
    runs, client = {}, None
    try:
        for workers in (0, 1, 2):
            live = {}
            if workers == 2:
                port = free_port()
                client = LiveClient(port, read=False).start()
                live = {"foxglove_port": port}
            # the same bag name in both runs (it is written into metadata.yaml)
            runs[workers] = run_pipeline("default", tmp_path / str(workers) / "bag", 120.0,
                                         127.0, models=MODELS, domain_id=DOMAIN,
                                         workers=workers,
                                         params={"report": False, "ego": 73,
                                                 "ego_model": MODELS[1], **live})
    finally:
        if client is not None:
            client.stop()
    assert client.error is None, client.error
    assert re.search(r"foxglove ws://127\.0\.0\.1:\d+: \d+ messages served to 1 client",
                     runs[2].text), runs[2].text
    inline = runs[0]
    counts = {name: t.count for name, t in bag_info(inline.bag).topics.items()}
    assert inline.games > 0 and counts["/hiergame/decisions"] == inline.games
    assert counts.get("/hiergame/plan", 0) > 0 and counts["/hiergame/evaluation"] > 0
    for workers in (1, 2):
        pooled = runs[workers]
        assert not pooled.rejected, workers
        assert inline.recorded == pooled.recorded and inline.published == pooled.published
        for name in ("bag_0.mcap", "metadata.yaml"):
            assert (inline.bag / name).read_bytes() == (pooled.bag / name).read_bytes(), \
                (workers, name)
        assert _without_live_view(inline.text.replace(str(inline.bag), "")) == \
            _without_live_view(pooled.text.replace(str(pooled.bag), "")), workers


def _without_live_view(text: str) -> str:
    """The recorder's end-of-run text without its Foxglove line."""
    return "\n".join(line for line in text.splitlines() if not line.startswith("foxglove ws:"))
