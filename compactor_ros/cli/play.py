"""``compactor play BAG [--rate R] [--loop] [--topics ...] [--clock] [--start-offset S]``: bag playback.

The arguments and :class:`PlayOptions` live in ``compactor_ros.bag.playback`` (no rclpy), shared with the
``player`` console script (``compactor_ros.nodes.player_node``), which this command runs.
"""

from __future__ import annotations

import argparse
from typing import Any

from compactor_ros.bag.playback import PlayOptions, add_arguments, open_bag, options_from_args

__all__ = ["PlayOptions", "add_arguments", "add_parser", "options_from_args", "run"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``play`` (rclpy is imported only when the command runs)."""
    p = subparsers.add_parser(
        "play",
        help="publish a recorded bag on its topics with its timing (like ros2 bag play)",
        description="Publish the messages of a rosbag2 bag (MCAP or sqlite3) on their topics with their "
        "recorded timing, optionally with /clock from the recorded time. ROS arguments go after --ros-args.",
    )
    add_arguments(p)
    p.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
                   help="arguments for rclpy (e.g. -r __node:=player2 -r /seat/imu:=/rec/seat/imu)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Play the bag until it ends (or forever with --loop): 0 when done, 128 + signal when stopped."""
    options = options_from_args(args)  # ConfigError on a bad value
    open_bag(options.bag)  # BagError before any ROS set-up

    from compactor_ros.nodes.player_node import run_player

    ros = ["--ros-args", *args.ros_args] if args.ros_args else []
    return run_player(options, ["compactor-play", *ros], "compactor play")
