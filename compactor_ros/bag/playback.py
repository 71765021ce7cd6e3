"""Playback without rclpy: the options of ``compactor play`` / ``player`` and the bag as raw messages.

The ``player`` node (``compactor_ros.nodes.player_node``) and the ``compactor play`` command
(``compactor_ros.cli.play``) both import from here, so that neither imports the other; building the
``compactor`` parser needs only the standard library (the reader loads when a bag is opened). The
messages come from :func:`compactor_ros.bag.reader.iter_raw` (log-time order across files, any storage
the reader supports).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from compactor_ros.errors import ConfigError

if TYPE_CHECKING:
    from compactor_ros.bag.storage import BagScan, TopicInfo

__all__ = ["PlayOptions", "PlaybackBag", "RawMessage", "add_arguments", "open_bag", "options_from_args"]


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
    p.add_argument("bag", help="rosbag2 bag directory, or one .mcap / .db3 file")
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


class RawMessage(NamedTuple):
    """One recorded message: topic, log time [ns], raw CDR bytes."""

    topic: str
    log_time_ns: int
    data: bytes


class PlaybackBag:
    """A rosbag2 bag (MCAP or sqlite3; a file or a bag directory) read as raw messages for playback.

    ``topics`` are known at once (summary / metadata); :meth:`messages` streams them in log-time order.
    """

    def __init__(self, path: str | Path) -> None:
        from compactor_ros.bag.storage import topic_info

        self.path = Path(path)
        self.topics: dict[str, TopicInfo] = topic_info(self.path)
        self._scans: list[BagScan] = []

    @property
    def truncated(self) -> bool:
        """True if a file ended in a partial record (known after a full pass of :meth:`messages`)."""
        return any(not s.complete for s in self._scans)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """All messages of ``topics`` (None: all) in log-time order across files."""
        from compactor_ros.bag.reader import iter_raw
        from compactor_ros.bag.storage import BagScan

        scan = BagScan(self.path)
        self._scans.append(scan)
        for topic, _typ, log_ns, _pub_ns, data in iter_raw(self.path, topics, scan=scan):
            yield RawMessage(topic, log_ns, data)


def open_bag(path: str | Path) -> PlaybackBag:
    """Open a bag for playback (BagError naming the file: missing, not a bag, bad metadata)."""
    return PlaybackBag(path)
