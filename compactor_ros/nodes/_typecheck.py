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

from compactor_ros.errors import ConfigError
from compactor_ros.nodes import error_line

__all__ = ["TopicTypeGuard", "type_conflicts"]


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
