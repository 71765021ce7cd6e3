"""rclpy nodes: thin adapters around the pure modules (the only package importing rclpy).

``plant_node`` (time master), ``controller_node``, ``metrics_node``, ``recorder_node``; parameters in
``_params`` (one table), QoS in ``_qos``, message conversion in ``_convert``. :func:`spin_main` is the
Jazzy ``main()`` idiom shared by the spinning nodes (spec/ros2.md §11).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["CpuMeter", "make_executor", "spin_main"]


class CpuMeter:
    """Process CPU time between the plant's 'running' and 'finished' states (benchmarks: what limits)."""

    def __init__(self) -> None:
        self.t0: float | None = None

    def start(self) -> None:
        import time

        if self.t0 is None:
            self.t0 = time.process_time()

    def report(self, steps: int) -> str:
        import time

        if self.t0 is None or steps <= 0:
            return "cpu: n/a"
        cpu = time.process_time() - self.t0
        return f"cpu: {cpu:.3f} s over {steps} steps ({1e6 * cpu / steps:.1f} us/step)"


def make_executor(kind: str, context: Any = None) -> Any:
    """``events`` → rclpy.experimental.EventsExecutor, ``single`` → SingleThreadedExecutor."""
    from rclpy.executors import SingleThreadedExecutor

    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin_main(factory: Callable[[], Any], args: Sequence[str] | None = None, name: str = "") -> int:
    """init → build the node → spin until SIGINT/SIGTERM/shutdown → ``node.finish()`` → destroy.

    A ``CompactorError`` while building the node is logged on one line and gives exit code 2.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from compactor_ros.errors import CompactorError
    from compactor_ros.nodes._params import usage, wants_help

    argv = list(args) if args is not None else sys.argv
    if name and wants_help(argv):
        print(usage(name))
        return 0
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = factory()
        executor = make_executor(getattr(node, "executor_kind", "single"))
        executor.add_node(node)
        ctx = node.context
        try:
            # spin_once loop, not spin(): the EventsExecutor's spin() does not return on SIGINT,
            # while spin_once raises ExternalShutdownException once rclpy's handler shut the context down
            while ctx.ok():
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        code = int(getattr(node, "exit_code", 0))
    except CompactorError as err:
        print(f"[ERROR] {err}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        if node is not None:
            finish = getattr(node, "finish", None)
            if finish is not None:
                finish()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
