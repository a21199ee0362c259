"""The nodes' start-up warm-up (issue 11: the ego planner's first plan) leaves no trace.

The game builder and the solver convert, serialise and (the solver) solve the paper's
illustrative example once before the first frame, publishing nothing.  Solving a game after
the warm-up must give exactly the bytes a task that never warmed up gives.
"""
from __future__ import annotations

from ros_env import require_interfaces

require_interfaces()

from hiergame_msgs import msg as M  # noqa: E402
from hiergame_planner import models as registry  # noqa: E402
from hiergame_planner.config import Config  # noqa: E402
from hiergame_planner.examples import illustrative_games  # noqa: E402
from hiergame_planner.msgs.convert import game_set_to_msg  # noqa: E402
from hiergame_planner.msgs.records import GameInfo  # noqa: E402
from hiergame_planner.msgs.wire import from_cdr  # noqa: E402
from hiergame_planner.nodes.common import serialized, warm_up_game_set  # noqa: E402
from hiergame_planner.nodes.solver import SolveTask, warm_up  # noqa: E402
from hiergame_planner.solver import Precisions  # noqa: E402


def _task() -> tuple[SolveTask, tuple]:
    core = Config()
    models = registry.MODELS
    precisions = {m.name: Precisions.from_config(m, core.solver, 1.0) for m in models}
    return SolveTask(tuple(m.name for m in models), core, precisions, 14, models[0].name), \
        models


def _decode(data: bytes):
    return from_cdr(data, M.HierGameSet)


def _bytes(solved) -> list[bytes]:
    """The CDR bytes of a ``SolveTask.solve`` result's messages (decisions, plan, markers)."""
    return [serialized(m) for m in solved[:3] if m is not None]


def test_the_warm_up_game_has_every_scheme_and_both_vehicles():
    msg = warm_up_game_set()
    assert [g.sampling for g in msg.games] == ["S(1)", "S(1+B)", "S(1+G)"]
    assert all([a.agent_id for a in g.agents] == [14, 26] for g in msg.games)


def test_a_game_solved_after_the_warm_up_gives_the_same_bytes():
    game = serialized(game_set_to_msg(illustrative_games(seed=3), GameInfo("g", time=2.0)))
    cold, models = _task()
    expected = _bytes(cold.solve(_decode(game), models))
    warm, models = _task()
    warm_up(warm, models, _decode)
    assert _bytes(warm.solve(_decode(game), models)) == expected
