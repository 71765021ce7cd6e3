"""``compactor play BAG [--rate R] [--loop] [--topics ...] [--clock] [--start-offset S]``: bag playback.

The arguments and :class:`PlayOptions` live here, free of rclpy, so that building the ``compactor``
parser imports no ROS; the ``player`` console script (``compactor_ros.nodes.player_node``) reuses them.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Any

from compactor_ros.errors import ConfigError

__all__ = ["PlayOptions", "add_arguments", "add_parser", "options_from_args", "run"]


@dataclass(frozen=True)
class PlayOptions:
    """Playback settings (command line of ``compactor play`` / ``player``)."""

    bag: str
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] | None = None
    clock: bool = False
    clock_hz: float = 100.0
    start_offset: float = 0.0
    wait_s: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ConfigError(f"--rate: {self.rate!r} must be a positive number")
        if not (math.isfinite(self.start_offset) and self.start_offset >= 0):
            raise ConfigError(f"--start-offset: {self.start_offset!r} must be >= 0 s")
        if not (math.isfinite(self.clock_hz) and self.clock_hz > 0):
            raise ConfigError(f"--clock-hz: {self.clock_hz!r} must be a positive number")
        if not (math.isfinite(self.wait_s) and self.wait_s >= 0):
            raise ConfigError(f"--wait: {self.wait_s!r} must be >= 0 s")


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return v


def _nonnegative(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The playback arguments, shared by ``compactor play`` and the ``player`` console script."""
    p.add_argument("bag", help="rosbag2 MCAP file or bag directory")
    p.add_argument("--rate", "-r", type=_positive, default=1.0, help="playback speed factor (default 1.0)")
    p.add_argument("--loop", "-l", action="store_true", help="start over at the end, until interrupted")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    p.add_argument("--clock", action="store_true",
                   help="publish /clock from the recorded time (a recorded /clock is then not replayed)")
    p.add_argument("--clock-hz", type=_positive, default=100.0,
                   help="with --clock: least /clock rate in bag time while waiting (default 100)")
    p.add_argument("--start-offset", type=_nonnegative, default=0.0, metavar="S",
                   help="start S seconds after the first message")
    p.add_argument("--wait", type=_nonnegative, default=0.0, metavar="S",
                   help="wait up to S s of wall time for a subscriber on every topic before playing")


def options_from_args(args: argparse.Namespace) -> PlayOptions:
    """PlayOptions from parsed :func:`add_arguments` arguments."""
    return PlayOptions(bag=args.bag, rate=args.rate, loop=args.loop,
                       topics=tuple(args.topics) if args.topics else None, clock=args.clock,
                       clock_hz=args.clock_hz, start_offset=args.start_offset, wait_s=args.wait)



def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``play`` (rclpy is imported only when the command runs)."""
    p = subparsers.add_parser(
        "play",
        help="publish a recorded bag on its topics with its timing (like ros2 bag play)",
        description="Publish a rosbag2 MCAP bag's messages on their topics with their recorded timing, "
        "optionally with /clock from the recorded time. ROS arguments go after --ros-args.",
    )
    add_arguments(p)
    p.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
                   help="arguments for rclpy (e.g. -r __node:=player2 -r /seat/imu:=/rec/seat/imu)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Play the bag until it ends (or forever with --loop); 0 when done (Ctrl-C: the root returns 130)."""
    options = options_from_args(args)  # ConfigError on a bad value

    import rclpy
    from rclpy.executors import ExternalShutdownException

    from compactor_ros.nodes.player_node import open_bag, play

    open_bag(options.bag)  # BagError before any ROS set-up
    ros_args = ["compactor-play", "--ros-args", *args.ros_args] if args.ros_args else None
    rclpy.init(args=ros_args)
    try:
        play(options)
    except ExternalShutdownException:
        return 130
    finally:
        rclpy.try_shutdown()
    return 0
