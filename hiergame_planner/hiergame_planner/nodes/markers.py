"""Visualisation for RViz and Foxglove (DESIGN.md 11): the map, the agents, the decisions.

* ``/hiergame/map_markers`` (replay, once, transient local): lanelet outlines and crosswalks;
* ``/hiergame/agent_markers`` (replay, every frame): a box per agent (vehicles blue,
  pedestrians and bicycles orange), with its id as text;
* ``/hiergame/plan_markers`` (solver, every game): the trajectory each player chooses under
  the solver's ``ego_model``, a line strip per player (the subject red, the others green),
  named by game so that Foxglove's 3D panel can filter them;
* ``/hiergame/game_markers`` (recorder, every game, and again once it is labelled): the
  subject's manoeuvre options coloured by the models' choices, with labels, plus the observed
  track once labelled (:func:`game_markers` of a :class:`~hiergame_planner.foxglove.game_view.
  GameView`; namespaces ``game/<subject>`` and ``labelled/<subject>``).

All in frame ``map``; agent and plan markers expire after ``lifetime`` seconds so that stale
ones vanish when the replay moves on.  Visualisation is best effort: these topics are not part
of the end-of-stream accounting, so a recorder may close before the last markers arrive.
"""
from __future__ import annotations

import math

from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from ..foxglove.game_view import OBSERVED_RGB as _OBSERVED
from ..msgs import rosidl as R

_VEHICLE, _OTHER = (0.2, 0.45, 0.9), (1.0, 0.6, 0.1)
_SUBJECT, _PLAYER = (0.9, 0.15, 0.15), (0.1, 0.75, 0.3)


def _marker(kind: int, ns: str, k: int, header, rgb, lifetime: float = 0.0, **fields) -> Marker:
    """One ADD marker in frame ``map`` (``header`` is shared, its frame id set), expiring after
    ``lifetime`` s; ``fields``: the :func:`~hiergame_planner.msgs.rosidl.marker` geometry."""
    header.frame_id = "map"
    sec = int(lifetime)
    return R.marker(header, ns, k, kind, rgb, (sec, int(round((lifetime - sec) * 1e9))),
                    **fields)


def map_markers(imap) -> MarkerArray:
    """Lanelet polygons and crosswalk outlines as two LINE_LIST markers."""

    def outline(k: int, name: str, polygons, rgb) -> Marker:
        points = []
        for ring in polygons:
            ring = list(ring) + [ring[0]]
            for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:]):
                points += [R.point(float(x0), float(y0), 0.0), R.point(float(x1), float(y1), 0.0)]
        return _marker(Marker.LINE_LIST, name, k, Header(), rgb, scale=(0.15, 0.0, 0.0),
                       points=points)

    return MarkerArray(markers=[
        outline(0, "lanelets", [l.polygon for l in imap.lanelets.values()], (0.6, 0.6, 0.6)),
        outline(1, "crosswalks", [c.polygon for c in imap.crosswalks], (1.0, 1.0, 1.0))])


def agent_markers(agents_msg, lifetime: float = 0.2) -> MarkerArray:
    """One box and one id label per agent of an ``AgentStateArray``."""
    out = []
    header = agents_msg.header
    for k, a in enumerate(agents_msg.agents):
        vehicle = a.type in ("car", "truck", "bus", "motorcycle")
        box = _marker(Marker.CUBE, "agents", k, header, _VEHICLE if vehicle else _OTHER,
                      lifetime, scale=(a.length, a.width, 1.5), position=(a.x, a.y, 0.75),
                      orientation=(0.0, 0.0, math.sin(a.yaw / 2), math.cos(a.yaw / 2)))
        label = _marker(Marker.TEXT_VIEW_FACING, "agent_ids", k, header, (1.0, 1.0, 1.0),
                        lifetime, scale=(0.0, 0.0, 1.2), position=(a.x, a.y, 2.5), text=a.id)
        out += [box, label]
    return MarkerArray(markers=out)


def plan_markers(decisions_msg, model: str, lifetime: float = 1.0) -> MarkerArray:
    """The chosen trajectory of every player under ``model`` as LINE_STRIP markers."""
    out = []
    for decision in decisions_msg.decisions:
        if decision.model != model:
            continue
        for k, agent in enumerate(decision.agents):
            if not agent.has_chosen:
                continue
            traj = agent.chosen_trajectory
            out.append(_marker(Marker.LINE_STRIP, f"plans/{decisions_msg.game_id}", k,
                               decisions_msg.header, _SUBJECT if k == 0 else _PLAYER, lifetime,
                               scale=(0.3, 0.0, 0.0),
                               points=[R.point(x, y, 0.2) for x, y in zip(traj.x, traj.y)]))
    return MarkerArray(markers=out)


def game_markers(view, header, lifetime: float = 1.0) -> MarkerArray:
    """A ``GameView`` as markers: per option a LINE_STRIP and a label at its end; once labelled
    the observed track (LINE_STRIP) and its manoeuvre.  Namespace ``game/<subject>`` before the
    labels, ``labelled/<subject>`` after, so a panel can show either."""
    ns = f"{'labelled' if view.labelled else 'game'}/{view.subject_id}"
    out = []
    for option in view.options:
        out += _path_markers(ns, 2 * option.index, header, option.rgb, lifetime,
                             0.25 + 0.35 * option.share, option.points, 0.3,
                             (1.0, 0.9, option.label))
    if view.observed is not None and len(view.observed):
        out += _path_markers(ns, 2 * len(view.options), header, _OBSERVED, lifetime, 0.35,
                             view.observed, 0.35,
                             (1.6, 1.0, f"observed: {view.observed_manoeuvre}"))
    return MarkerArray(markers=out)


def _path_markers(ns: str, k: int, header, rgb, lifetime: float, width: float, xy, z: float,
                  label: tuple) -> list[Marker]:
    """A LINE_STRIP (id ``k``) through the (n, 2) points ``xy`` at height ``z`` and a text
    (id ``k + 1``) at its end; ``label``: (text height, text size, text)."""
    x, y = xy[-1]
    height, size, text = label
    return [_marker(Marker.LINE_STRIP, ns, k, header, rgb, lifetime, scale=(width, 0.0, 0.0),
                    points=R.points(xy, z)),
            _marker(Marker.TEXT_VIEW_FACING, ns, k + 1, header, rgb, lifetime,
                    scale=(0.0, 0.0, size), position=(float(x), float(y), height), text=text)]
