"""Topic-type guard: a subscription remapped onto a topic of another type is a one-line error.

rclpy never matches a subscription with a publisher of another type and says nothing, so a wrong
``-r /seat/imu:=/seat/suspension`` (or a ``topics.*`` parameter pointing at the wrong topic) would leave
a node silently waiting. :class:`TopicTypeGuard` compares, from a steady-clock timer, the graph's types of
every subscribed topic (after remapping) with the type the node expects. The first conflict prints one
stderr line naming the node, the topic and both types (the ``spin_main`` error format), sets the node's
``exit_code`` to 2 and ``done``, so ``spin_main`` returns 2. (Raising from the callback would make the
EventsExecutor log a multi-line traceback first.)
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import Any

from rclpy.clock import Clock, ClockType

from compactor_ros.bag.schema import TOPICS
from compactor_ros.errors import ConfigError
from compactor_ros.nodes import error_line
from compactor_ros.nodes._rosargs import rcl_error_text

__all__ = ["TopicTypeGuard", "check_topic_types", "type_conflicts"]


def type_conflicts(node: Any, endpoints: Iterable[tuple[str, str]]) -> list[str]:
    """Endpoints ``(resolved topic, expected type)`` whose topic the graph knows with another type.

    Best effort: only endpoints discovered so far are seen; our own subscription contributes the
    expected type and is ignored.
    """
    known = dict(node.get_topic_names_and_types())
    out = []
    for name, want in endpoints:
        others = [t for t in known.get(name, []) if t != want]
        if others:
            out.append(f"{name} has type {', '.join(others)} in the graph, this node expects {want} "
                       "(wrong remapping or topics.* parameter?)")
    return out


class TopicTypeGuard:
    """Check the subscribed topics' types every ``period_s`` of steady time for ``duration_s``.

    Parameters
    ----------
    node
        The node (its ``get_topic_names_and_types`` and timers are used).
    subscriptions
        ``(subscription, expected type)``, e.g. ``(sub, "sensor_msgs/msg/Imu")``; the resolved name is
        ``subscription.topic_name``.
    period_s
        Check period [s] (steady clock, so it runs before any /clock arrives).
    duration_s
        Stop checking after this long [s]; 0 = keep checking.
    """

    def __init__(self, node: Any, subscriptions: Iterable[tuple[Any, str]], period_s: float = 0.5,
                 duration_s: float = 0.0) -> None:
        self.node = node
        self.endpoints = [(s.topic_name, t) for s, t in subscriptions]
        self._left = int(duration_s / period_s) if duration_s > 0 else -1
        self.error: ConfigError | None = None
        self.timer = node.create_timer(period_s, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def check(self) -> None:
        """On the first conflicting topic: one error line, ``exit_code = 2``, context shut down."""
        clash = type_conflicts(self.node, self.endpoints)
        if clash:
            self.timer.cancel()
            self.error = ConfigError(f"topic type mismatch: {clash[0]}")
            print(error_line(self.node.get_name(), str(self.error)), file=sys.stderr, flush=True)
            self.node.exit_code = 2
            self.node.done = True  # spin_main (or the plant's loop) ends the node
        if self._left > 0:
            self._left -= 1
            if self._left == 0:
                self.timer.cancel()


#: Message types of the ``topics.*`` parameters that are not bag topics (schema.TOPICS has the others).
_TOPIC_TYPES = {"ack": "std_msgs/msg/Header", "config": "std_msgs/msg/String",
                "steps": "std_msgs/msg/UInt8MultiArray"}


def _rclpy_topics(node: Any) -> list[tuple[str, str, str]]:
    """(label, topic, type) of the endpoints rclpy itself gives the node (log, parameter events, clock)."""
    out = [("the node's log", "/rosout", "rcl_interfaces/msg/Log"),
           ("the node's parameter events", "/parameter_events", "rcl_interfaces/msg/ParameterEvent")]
    if node.has_parameter("use_sim_time") and node.get_parameter("use_sim_time").value:
        out.append(("use_sim_time's clock", "/clock", "rosgraph_msgs/msg/Clock"))
    return out


def check_topic_types(node: Any, values: dict[str, Any]) -> None:
    """ConfigError when two of the node's endpoints of different types resolve to one topic.

    Every ``topics.*`` value is resolved as rclpy will (``node.resolve_topic_name``: ``-r`` remappings and
    the namespace applied); rmw would otherwise refuse the second endpoint with a multi-line error dump.
    """
    seen = {node.resolve_topic_name(topic): (label, msgtype) for label, topic, msgtype in _rclpy_topics(node)}
    for name, value in values.items():
        key = name.removeprefix("topics.")
        msgtype = TOPICS[key].msgtype if key in TOPICS else _TOPIC_TYPES.get(key)
        if not name.startswith("topics.") or msgtype is None or not isinstance(value, str):
            continue
        try:
            resolved = node.resolve_topic_name(value)
        except Exception as exc:  # InvalidTopicNameException / RCLError: one line
            raise ConfigError(f"{node.get_name()}: {name}: {value!r} is not a valid topic name "
                              f"({rcl_error_text(exc)})") from None
        other = seen.setdefault(resolved, (name, msgtype))
        if other[1] != msgtype:
            raise ConfigError(f"{node.get_name()}: topic type mismatch: {other[0]} ({other[1]}) and {name} "
                              f"({msgtype}) both resolve to {resolved} (check the -r remappings and "
                              "topics.* values)")
