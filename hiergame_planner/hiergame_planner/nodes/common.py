"""What the four nodes share: topics, QoS, parameters from the one ``Config``, and robustness.

* **Topics** (DESIGN.md 1, 11) are the constants below.
* **QoS**: the data streams are reliable with a deep keep-last history (``qos_depth``,
  default 10,000 messages = 1,000 s of frames), so a slow consumer falls behind instead of
  losing messages; what is sent once (dataset info, map markers) is transient local.
* **Parameters**: every node declares ``config`` (a YAML file in the format of
  :meth:`hiergame_planner.config.Config.from_yaml`) and the dotted parameters of the config
  sections it uses (``Config.flat()`` names, e.g. ``utility.sigma``), each with its type and
  a description; a parameter set on the command line overrides the file.
* **Robustness**: :meth:`PipelineNode.subscribe` wraps every callback; a message that fails
  validation (``MessageError`` names the field) or processing is logged with topic and stamp,
  counted in ``rejected``, and the node goes on.
* **Discovery**: :class:`GatedPublisher` holds messages until the expected number of
  subscribers is matched, so nothing is published into the void while DDS discovers peers
  (which takes up to a few seconds) -- waiting for matches, never sleeping.
"""
from __future__ import annotations

import struct
import sys
import time
import traceback
from collections import deque
from typing import Any, Callable, Iterable, Mapping

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from hiergame_msgs_py.cdr import CanonicalCdr
from hiergame_msgs_py.definitions import full_text
from hiergame_msgs_py.mcap_io import type_name_of

from ..config import Config
from ..examples import illustrative_games
from ..msgs.convert import game_set_to_msg
from ..msgs.records import GameInfo

TOPIC_CLOCK = "/clock"
TOPIC_DATASET = "/hiergame/dataset"
TOPIC_AGENTS = "/hiergame/agents"
TOPIC_SIGNALS = "/hiergame/signals"
TOPIC_MARKERS = "/hiergame/map_markers"
TOPIC_AGENT_MARKERS = "/hiergame/agent_markers"
TOPIC_PLAN_MARKERS = "/hiergame/plan_markers"
TOPIC_GAME_MARKERS = "/hiergame/game_markers"
TOPIC_GAMES = "/hiergame/games"
TOPIC_DECISIONS = "/hiergame/decisions"
TOPIC_PLAN = "/hiergame/plan"
TOPIC_EVALUATION = "/hiergame/evaluation"
TOPIC_SUMMARY = "/hiergame/evaluation_summary"
TOPIC_END = "/hiergame/end"

#: A builtin_interfaces/Time in little-endian CDR: int32 sec, uint32 nanosec.
_TIME = struct.Struct("<iI")

#: Default depth of the data streams' keep-last history.
QOS_DEPTH = 10000

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
_ARRAYS = {bool: ParameterType.PARAMETER_BOOL_ARRAY,
           int: ParameterType.PARAMETER_INTEGER_ARRAY,
           float: ParameterType.PARAMETER_DOUBLE_ARRAY,
           str: ParameterType.PARAMETER_STRING_ARRAY}


def stream_qos(depth: int = QOS_DEPTH) -> QoSProfile:
    """Reliable, volatile, keep the last ``depth`` messages."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos(depth: int = 1) -> QoSProfile:
    """Reliable, transient local: late joiners get each publisher's last message.  A topic
    several nodes publish on (``/hiergame/end``) is subscribed with a deeper history, so that
    messages arriving together do not overwrite each other."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def parameter_type(value: Any) -> int:
    """The ROS parameter type of a config value (lists become typed arrays)."""
    if isinstance(value, (list, tuple)):
        kinds = {type(v) for v in value} or {float}
        kind = float if kinds <= {int, float} and float in kinds else kinds.pop()
        return _ARRAYS[kind]
    return _TYPES[type(value)]


def stamp_reader(msg_type: type) -> Callable[[bytes], float | None] | None:
    """For messages of ``msg_type``, a function giving :func:`stamp_of` straight from their
    CDR bytes -- without decoding the message (issue 11: the recorder decoded every message
    it records, marker arrays included, only to read the stamp) -- or None when that needs
    the decoded message.  A type whose first field is ``std_msgs/Header header`` or a
    ``builtin_interfaces/Time`` named ``stamp`` or ``clock`` has that time at the start of
    the payload (int32 sec, uint32 nanosec after the 4-byte encapsulation header); a type with
    none of those fields has no stamp."""
    fields = list(msg_type.get_fields_and_field_types().items())
    first = fields[0] if fields else None
    if first in (("header", "std_msgs/Header"), ("stamp", "builtin_interfaces/Time"),
                 ("clock", "builtin_interfaces/Time")):
        def read(data: bytes) -> float:
            sec, nanosec = _TIME.unpack_from(data, 4)
            return sec + nanosec * 1e-9
        return read
    if not {"header", "stamp", "clock"} & {name for name, _ in fields}:
        return lambda data: None
    return None


def stamp_of(msg: Any) -> float | None:
    """Seconds of a message's header stamp (or ``stamp``/``clock`` field), if it has one."""
    for holder in (getattr(msg, "header", None), msg):
        for field in ("stamp", "clock"):
            stamp = getattr(holder, field, None)
            if stamp is not None and hasattr(stamp, "sec"):
                return stamp.sec + stamp.nanosec * 1e-9
    return None


class GatedPublisher:
    """A publisher that queues messages until ``min_subscribers`` are matched."""

    def __init__(self, node: Node, msg_type: type, topic: str, qos: QoSProfile,
                 min_subscribers: int):
        self.publisher = node.create_publisher(msg_type, topic, qos)
        self.topic, self.min_subscribers = topic, int(min_subscribers)
        self._queue: deque = deque()
        self.published = 0

    @property
    def matched(self) -> bool:
        return self.publisher.get_subscription_count() >= self.min_subscribers

    def publish(self, msg: Any) -> None:
        self._queue.append(msg)
        self.release()

    def release(self) -> int:
        """Publish what is queued if the subscribers are there; how many were sent."""
        sent = 0
        while self._queue and self.matched:
            self.publisher.publish(self._queue.popleft())
            self.published += 1
            sent += 1
        return sent

    @property
    def waiting(self) -> int:
        return len(self._queue)


class PipelineNode(Node):
    """A member-function node with the shared configuration, counters and guarded callbacks."""

    #: Config sections whose dotted parameters the node declares.
    SECTIONS: tuple[str, ...] = ()

    def __init__(self, name: str, qos_events: bool = True, **kwargs):
        """``qos_events`` False: no default QoS event handlers (the incompatible-QoS and
        -type warnings) on the node's publishers and subscriptions.  For the in-process
        harness, whose QoS all come from this module: each handler is a waitable that every
        executor spin collects and enters again (four nodes, 74 handlers: 2.0 -> 0.6 ms CPU
        per ``spin_once``).  Nodes started on their own keep them."""
        self._qos_events = bool(qos_events)  # before Node.__init__: it creates publishers
        super().__init__(name, **kwargs)
        self.rejected: dict[str, int] = {}
        self.received: dict[str, int] = {}
        self.config = self._declare_config()
        self.qos_depth = self.declare_int("qos_depth", QOS_DEPTH,
                                          "history depth of the data streams", 1, 10 ** 7)
        self.min_subscribers = self.declare_int(
            "min_subscribers", 1, "subscribers to wait for before publishing outputs", 0, 100)
        self._gated: list[GatedPublisher] = []
        self._warned: dict[str, float] = {}
        self._release_timer = self.create_timer(0.05, self._release)

    # ------------------------------------------------------------------ parameters
    def declare_int(self, name: str, default: int, description: str, low: int, high: int) -> int:
        descriptor = ParameterDescriptor(
            description=description, type=ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=low, to_value=high, step=0)])
        return int(self.declare_parameter(name, default, descriptor).value)

    def declare_float(self, name: str, default: float, description: str, low: float,
                      high: float) -> float:
        descriptor = ParameterDescriptor(
            description=description, type=ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)])
        return float(self.declare_parameter(name, float(default), descriptor).value)

    def declare_value(self, name: str, default: Any, description: str,
                      any_type: bool = False) -> Any:
        """A parameter typed like ``default`` (``any_type``: a number or a string)."""
        descriptor = ParameterDescriptor(description=description, dynamic_typing=any_type) \
            if any_type else ParameterDescriptor(description=description,
                                                 type=parameter_type(default))
        return self.declare_parameter(name, default, descriptor).value

    def _declare_config(self) -> Config:
        """``config`` (YAML) plus the node's dotted parameters; set ones override the file."""
        path = self.declare_value("config", "", "hiergame YAML config file ('' = defaults)")
        base = Config.from_yaml(path) if path else Config()
        flat = base.flat()
        for key, value in flat_subset(base, self.SECTIONS).items():
            descriptor = ParameterDescriptor(
                description=f"hiergame config {key} (hiergame_planner.config; default "
                            f"{value!r})", type=parameter_type(value))
            flat[key] = _plain(self.declare_parameter(key, _ros_value(value), descriptor).value,
                               value)
        return Config.from_flat(flat)

    # ------------------------------------------------------------------ pub / sub
    def create_publisher(self, *args, **kwargs):
        """``Node.create_publisher``; without ``qos_events``, with no default event handlers."""
        if not self._qos_events:
            kwargs.setdefault("event_callbacks",
                              PublisherEventCallbacks(use_default_callbacks=False))
        return super().create_publisher(*args, **kwargs)

    def create_subscription(self, *args, **kwargs):
        """``Node.create_subscription``; without ``qos_events``, no default event handlers."""
        if not self._qos_events:
            kwargs.setdefault("event_callbacks",
                              SubscriptionEventCallbacks(use_default_callbacks=False))
        return super().create_subscription(*args, **kwargs)

    def gated(self, msg_type: type, topic: str, qos: QoSProfile | None = None
              ) -> GatedPublisher:
        pub = GatedPublisher(self, msg_type, topic, qos or stream_qos(self.qos_depth),
                             self.min_subscribers)
        self._gated.append(pub)
        return pub

    def _release(self) -> None:
        """Timer: publish what waited for subscribers; say every 10 s what still waits."""
        now = time.monotonic()
        for pub in self._gated:
            pub.release()
            if not pub.waiting:
                self._warned.pop(pub.topic, None)
                continue
            since = self._warned.setdefault(pub.topic, now)  # waiting since, or last warned
            if now - since >= 10.0:
                self._warned[pub.topic] = now
                self.get_logger().warning(
                    f"{pub.waiting} messages on {pub.topic} wait for "
                    f"{pub.min_subscribers} subscriber(s) "
                    f"({pub.publisher.get_subscription_count()} matched so far)")

    def subscribe(self, msg_type: type, topic: str, callback: Callable[..., None],
                  qos: QoSProfile | None = None, raw: bool = False,
                  decode: bool | Callable[[bytes], Any] = True):
        """Subscribe with a guarded callback (see the module docstring).  ``raw``: the
        callback gets ``(msg, cdr_bytes)``, the message and the bytes it came as (``msg`` is
        None unless ``decode``; ``decode`` a function: the message is ``decode(cdr_bytes)``,
        e.g. a light message, :func:`hiergame_planner.msgs.wire.cdr_decoder`)."""
        read = (lambda data: deserialize_message(data, msg_type)) if decode is True else decode

        def guarded(data):
            self.received[topic] = self.received.get(topic, 0) + 1
            msg = None if raw else data
            try:
                if raw:
                    msg = read(data) if read else None
                    callback(msg, bytes(data))
                else:
                    callback(msg)
            except Exception as exc:  # noqa: BLE001 -- one bad message must not stop the node
                self.reject(topic, msg, exc)
        return self.create_subscription(msg_type, topic, guarded,
                                        qos or stream_qos(self.qos_depth), raw=raw)

    def reject(self, topic: str, msg: Any, exc: Exception) -> None:
        """Log a message that could not be used (topic, stamp, what was wrong) and count it."""
        self.rejected[topic] = self.rejected.get(topic, 0) + 1
        stamp = stamp_of(msg) if msg is not None else None
        where = f"{topic} at t={stamp:.3f} s" if stamp is not None else topic
        detail = str(exc) if isinstance(exc, ValueError) else \
            f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}"
        self.get_logger().error(f"rejected a message on {where}: {detail}")

    #: the node's worker processes (:class:`.workers.OrderedPool`), if it has any
    pool = None

    def idle(self) -> bool:
        """Nothing queued for publication and no worker task pending (the harness's
        quiescence test)."""
        return all(p.waiting == 0 for p in self._gated) and (
            self.pool is None or not self.pool.pending)

    def destroy_node(self) -> None:
        """Stop the worker processes, if any, then the node."""
        if self.pool is not None:
            self.pool.close()
            self.pool = None
        super().destroy_node()


def _plain(value: Any, like: Any) -> Any:
    """A ROS parameter value in the type of the config default (arrays become lists)."""
    if isinstance(like, (list, tuple)):
        kind = type(like[0]) if like else None
        return [kind(x) if kind in (int, float) else x for x in value]
    return float(value) if isinstance(like, float) else value


def _ros_value(value: Any) -> Any:
    """A config default as a ROS parameter value (number lists with a float: all floats)."""
    if isinstance(value, (list, tuple)):
        if any(isinstance(v, float) for v in value):
            return [float(v) for v in value]
        return list(value)
    return value


def overrides(values: Mapping[str, Any]) -> list[Parameter]:
    """``parameter_overrides`` for a node from a plain mapping (the harness's way in)."""
    return [Parameter(name, value=value) for name, value in values.items()]


def flat_subset(cfg: Config, sections: Iterable[str]) -> dict[str, Any]:
    """The non-None dotted config values of ``sections`` (what a node declares)."""
    sections = tuple(sections)
    return {k: v for k, v in cfg.flat().items() if v is not None and k.split(".")[0] in sections}


def spin_node(node_class: type, argv=None) -> int:
    """Run one node until shutdown (Ctrl-C) or until it sets ``finished``; then ``close`` it."""


    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = node_class()
        while rclpy.ok() and not getattr(node, "finished", False):
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError, KeyError) as exc:  # a bad parameter, dataset, map or bag path
        if node is not None:
            raise
        print(f"{node_class.__name__}: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    finally:
        if node is not None:
            if hasattr(node, "close"):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


#: This process's CDR walkers, one per message type serialized (:func:`serialized`).
_CDR = CanonicalCdr()


def serialized(msg) -> bytes:
    """``msg`` as the CDR bytes its publisher sends, for a node to publish as they are.
    ``serialize_message`` on Fast DDS returns a buffer sized by the type's size estimate, so
    it is cut to the message's own length (:meth:`CanonicalCdr.trimmed`, padding zeroed);
    the inline publisher sends exactly that length, and the recorder accepts no more."""
    name = type_name_of(msg)
    _CDR.add(name, full_text(name))  # once per type (the schema text is cached)
    return _CDR.trimmed(serialize_message(msg), name)


def warm_up_game_set():
    """A small real ``HierGameSet``: the paper's illustrative example (:mod:`..examples`,
    two vehicles) under every sampling scheme.  A node converts, serialises and (the solver)
    solves it once at start-up, publishing nothing, so that the first planning step does not
    pay the first calls of each code path and type support (issue 11: in a fresh process the
    first game's message, solve and output serialisation took about 0.16 s against 0.02 s for
    the next ones -- the ego planner's first plan)."""
    return game_set_to_msg(illustrative_games(), GameInfo("warm-up"))
