"""AgentGame.label_predicates: the label context's predicates survive the ROS message (the
recorder's labeller breaks ties with them exactly as the batch builder does)."""
from __future__ import annotations

import pytest

from ros_env import require_interfaces

require_interfaces()

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from hiergame_planner.msgs import convert as cv  # noqa: E402
from hiergame_planner.msgs.records import GameInfo  # noqa: E402
from hiergame_planner.examples import illustrative_games  # noqa: E402
from hiergame_planner.observed import LabelContext  # noqa: E402
from hiergame_planner.scene.rules import Pred  # noqa: E402
from hiergame_planner.scene.tasks import Task  # noqa: E402


def _info(spec):
    contexts = tuple(LabelContext(Task.LEFT_TURN, has_lead=bool(i), available=a.manoeuvres,
                                  predicates={Pred.TURNING, Pred.ALL_WAY_STOP}
                                  if i == 0 else (), lead_id="17" if i else None)
                     for i, a in enumerate(spec.agents))
    return GameInfo("g", "d", 3.0, 30, label_contexts=contexts)


def test_label_predicates_round_trip():
    spec = illustrative_games()["S(1)"]
    msg = cv.game_to_msg(spec, _info(spec))
    assert list(msg.agents[0].label_predicates) == ["all_way_stop", "turning"]
    msg = deserialize_message(serialize_message(msg), type(msg))
    _, info = cv.game_from_msg(msg)
    assert info.label_contexts == _info(spec).label_contexts
    assert info.label_contexts[0].predicates == ("all_way_stop", "turning")
    assert info.label_contexts[1].predicates == ()
    assert (msg.agents[0].label_lead_id, info.label_contexts[0].lead_id) == ("", None)
    assert info.label_contexts[1].lead_id == "17"


def test_an_unknown_predicate_names_the_field():
    spec = illustrative_games()["S(1)"]
    msg = cv.game_to_msg(spec, _info(spec))
    msg.agents[0].label_predicates = ["turning", "flying"]
    with pytest.raises(cv.MessageError, match=r"agents\[0\]\.label_predicates\[1\]: unknown "
                                              r"value 'flying'"):
        cv.game_from_msg(msg)
