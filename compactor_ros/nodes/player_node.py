"""Bag player: publish a rosbag2 MCAP's messages on their topics with their recorded timing (issue 7).

``ros2 bag play`` is not available to pip users (spec/ros2.md §1), so this node does its job for the
product's topics: it reads raw CDR from the MCAP (no decoding, no re-serialisation), and publishes the
bytes with rclpy publishers created for the explicitly imported message class of each topic
(``Publisher.publish`` accepts ``bytes``). Messages go out in ``log_time`` order at
``t_wall = t_start + (log_time − t_first)/rate``. With ``--clock`` a recorded ``/clock`` is not replayed;
instead the player publishes ``rosgraph_msgs/Clock`` = the bag time (log_time) of each new message
instant, before that instant's messages (the plant's order, spec/ros2.md §6), and at least every
``1/clock_hz`` of bag time while waiting.

A bag whose recorder was killed (no summary, truncated last chunk) is played up to its last complete
chunk with a warning.
"""

from __future__ import annotations

import argparse
import heapq
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64, String

from compactor_ros.cli.play import PlayOptions, add_arguments, options_from_args
from compactor_ros.errors import BagError, CompactorError

__all__ = ["MSG_TYPES", "Bag", "BagPlayer", "RawMessage", "main", "open_bag", "play"]

#: Message types the player can publish: ``pkg/msg/Type`` → explicitly imported class (no rosidl_runtime_py).
MSG_TYPES: dict[str, type] = {
    "sensor_msgs/msg/Imu": Imu,
    "sensor_msgs/msg/JointState": JointState,
    "rosgraph_msgs/msg/Clock": Clock,
    "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray,
    "std_msgs/msg/String": String,
    "std_msgs/msg/Float64": Float64,
    "geometry_msgs/msg/WrenchStamped": WrenchStamped,
}

CLOCK_TOPIC = "/clock"
_CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: Publisher depth floor, as the product's sensor QoS (bag/schema.py SENSOR_QOS): a reliable KEEP_LAST
#: writer drops its oldest unacknowledged sample when a slow reader lets the history fill up.
_MIN_DEPTH = 1000


# ----------------------------------------------------------------------------- bag access (mcap only)
@dataclass(frozen=True)
class RawMessage:
    """One recorded message: topic, log time [ns], raw CDR bytes."""

    topic: str
    log_time_ns: int
    data: bytes


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic: name, ``pkg/msg/Type``, offered QoS YAML (may be empty), count (-1: unknown)."""

    name: str
    msgtype: str
    qos_yaml: str
    count: int


def _mcap_files(path: Path) -> list[Path]:
    if not path.exists():
        raise BagError(f"bag not found: {path}")
    if path.is_file():
        return [path]
    meta = path / "metadata.yaml"
    files: list[Path] = []
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            files = [path / p for p in info.get("relative_file_paths", [])]
        except (yaml.YAMLError, KeyError, TypeError):
            files = []
    files = [f for f in files if f.is_file()] or sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"no .mcap file in bag directory {path}")
    return files


class _McapFile:
    """Channels and messages of one MCAP file, via its summary or, if there is none, a linear scan."""

    def __init__(self, path: Path) -> None:
        from mcap.exceptions import McapError
        from mcap.reader import SeekingReader

        self.path = path
        self.truncated = False
        try:
            with path.open("rb") as fh:
                reader = SeekingReader(fh)
                header = reader.get_header()
                try:
                    summary = reader.get_summary()
                except Exception:  # no valid footer: the writer was killed; scan linearly
                    summary = None
        except (McapError, OSError, ValueError, EOFError) as exc:
            raise BagError(f"{path}: not a readable MCAP file ({type(exc).__name__})") from None
        if header.profile != "ros2":
            raise BagError(f"{path}: MCAP profile {header.profile!r} is not 'ros2'")
        self.topics: dict[str, TopicInfo] = {}
        if summary is not None and summary.chunk_indexes:
            counts = summary.statistics.channel_message_counts if summary.statistics else {}
            self._indexed = True
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                self._add_topic(ch.topic, schema.name if schema else "", ch.metadata,
                                counts.get(cid, -1))
        else:
            self._indexed = False
            for _ in self._scan(collect_only=True):
                pass

    def _add_topic(self, topic: str, msgtype: str, metadata: dict[str, str], count: int) -> None:
        old = self.topics.get(topic)
        if old is not None and old.msgtype != msgtype:
            raise BagError(f"{self.path}: topic {topic} recorded with two types ({old.msgtype}, {msgtype})")
        n = count if old is None else (old.count + count if old.count >= 0 and count >= 0 else -1)
        self.topics[topic] = TopicInfo(topic, msgtype, metadata.get("offered_qos_profiles", ""), n)

    def _scan(self, collect_only: bool = False, topics: set[str] | None = None) -> Iterator[RawMessage]:
        """Linear read of every record; stops quietly at a truncated or corrupt tail."""
        from mcap.records import Channel, Chunk, Message, Schema
        from mcap.stream_reader import StreamReader, breakup_chunk

        schemas: dict[int, str] = {}
        channels: dict[int, str] = {}
        with self.path.open("rb") as fh:
            records = StreamReader(fh, skip_magic=False).records
            while True:
                try:
                    rec = next(records)
                except StopIteration:
                    break
                except Exception:  # EndOfFile, bad length, CRC: recorder killed mid-write
                    self.truncated = True
                    break
                try:
                    inner = breakup_chunk(rec) if isinstance(rec, Chunk) else [rec]
                except Exception:
                    self.truncated = True
                    break
                batch: list[RawMessage] = []
                for r in inner:
                    if isinstance(r, Schema):
                        schemas[r.id] = r.name
                    elif isinstance(r, Channel):
                        channels[r.id] = r.topic
                        if collect_only:
                            self._add_topic(r.topic, schemas.get(r.schema_id, ""), r.metadata, -1)
                    elif isinstance(r, Message) and not collect_only:
                        topic = channels.get(r.channel_id)
                        if topic is not None and (topics is None or topic in topics):
                            batch.append(RawMessage(topic, r.log_time, bytes(r.data)))
                batch.sort(key=lambda m: m.log_time_ns)  # a chunk is time-ordered by the writer
                yield from batch

    def messages(self, topics: set[str] | None) -> Iterator[RawMessage]:
        if not self._indexed:
            yield from self._scan(topics=topics)
            return
        from mcap.reader import SeekingReader

        with self.path.open("rb") as fh:
            reader = SeekingReader(fh)
            for _schema, channel, msg in reader.iter_messages(
                topics=sorted(topics) if topics is not None else None, log_time_order=True
            ):
                yield RawMessage(channel.topic, msg.log_time, bytes(msg.data))


class Bag:
    """A rosbag2 MCAP bag (a ``.mcap`` file or a bag directory) read as raw messages."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.files = [_McapFile(f) for f in _mcap_files(self.path)]
        self.topics: dict[str, TopicInfo] = {}
        for f in self.files:
            for name, info in f.topics.items():
                old = self.topics.get(name)
                if old is not None and old.msgtype != info.msgtype:
                    raise BagError(f"{self.path}: topic {name} has two types ({old.msgtype}, {info.msgtype})")
                count = info.count if old is None else -1 if -1 in (old.count, info.count) \
                    else old.count + info.count
                self.topics[name] = TopicInfo(name, info.msgtype, info.qos_yaml, count)

    @property
    def truncated(self) -> bool:
        """True if a file ended in a partial record (known after a full pass for unindexed files)."""
        return any(f.truncated for f in self.files)

    def messages(self, topics: set[str] | None = None) -> Iterator[RawMessage]:
        """All messages of ``topics`` (None: all) in log-time order across files."""
        its = [f.messages(topics) for f in self.files]
        yield from heapq.merge(*its, key=lambda m: m.log_time_ns)


def open_bag(path: str | Path) -> Bag:
    """Open a bag for playback (BagError: missing, not MCAP, not the ros2 profile)."""
    return Bag(path)


def qos_from_metadata(qos_yaml: str) -> QoSProfile:
    """The first offered profile of rosbag2 channel metadata (v8 ints or v9 strings); reliable if absent."""
    prof = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}
    try:
        data = yaml.safe_load(qos_yaml) if qos_yaml else None
    except yaml.YAMLError:
        data = None
    if isinstance(data, list) and data and isinstance(data[0], dict):
        d = data[0]
        v8 = {"reliability": {1: "reliable", 2: "best_effort"},
              "durability": {1: "transient_local", 2: "volatile"},
              "history": {1: "keep_last", 2: "keep_all"}}
        for key in ("history", "reliability", "durability"):
            val = d.get(key)
            val = v8[key].get(val, val) if isinstance(val, int) else val
            if val in ("keep_last", "keep_all", "reliable", "best_effort", "volatile", "transient_local"):
                prof[key] = val
        if isinstance(d.get("depth"), int) and d["depth"] > 0:
            prof["depth"] = d["depth"]
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if prof["history"] == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=max(int(prof["depth"]), _MIN_DEPTH),
        reliability=(ReliabilityPolicy.BEST_EFFORT if prof["reliability"] == "best_effort"
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if prof["durability"] == "transient_local"
                    else DurabilityPolicy.VOLATILE),
    )


# ----------------------------------------------------------------------------- the node
class BagPlayer(Node):
    """Publishes a bag with its recorded timing; driven by :meth:`poll` (no threads, no timers).

    ``poll(now)`` publishes every message due at wall time ``now`` [s, any monotonic clock] and returns
    the seconds until the next one (None when playback has ended), so the caller can wait with
    ``executor.spin_once(timeout_sec=...)`` and tests can interleave it with their own subscribers.
    """

    def __init__(self, options: PlayOptions, bag: Bag | None = None, *, context: Any = None,
                 node_name: str = "player") -> None:
        super().__init__(node_name, context=context)
        self.options = options
        self.bag = bag if bag is not None else open_bag(options.bag)
        wanted = set(options.topics) if options.topics else set(self.bag.topics)
        missing = sorted(wanted - set(self.bag.topics))
        if missing:
            raise BagError(f"{self.bag.path}: topic(s) not in the bag: {', '.join(missing)} "
                           f"(recorded: {', '.join(sorted(self.bag.topics))})")
        if options.clock:
            wanted.discard(CLOCK_TOPIC)  # replaced by the player's own clock
        unknown = sorted(f"{t} ({self.bag.topics[t].msgtype or 'no schema'})" for t in wanted
                         if self.bag.topics[t].msgtype not in MSG_TYPES)
        if unknown:
            raise BagError(f"{self.bag.path}: cannot play message type of {', '.join(unknown)}; "
                           f"supported: {', '.join(MSG_TYPES)} (select topics with --topics)")
        self.played_topics = sorted(wanted)
        self._pubs = {}
        for t in self.played_topics:
            try:
                self._pubs[t] = self.create_publisher(MSG_TYPES[self.bag.topics[t].msgtype], t,
                                                      qos_from_metadata(self.bag.topics[t].qos_yaml))
            except RCLError as exc:  # e.g. this process already uses the topic with another type
                raise BagError(f"cannot publish {t} as {self.bag.topics[t].msgtype}: "
                               f"{str(exc).split(',')[0]}") from None
        self._clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, _CLOCK_QOS) if options.clock else None
        self.published = 0
        self.loops = 0
        self._it: Iterator[RawMessage] | None = None
        self._next: RawMessage | None = None
        self._t_first_ns: int | None = None  # bag time that maps onto wall start
        self._wall0: float | None = None
        self._last_clock_ns: int | None = None
        self._warned_truncated = False
        self._restart()

    # -- playback state
    def _restart(self) -> None:
        self._it = self.bag.messages(set(self.played_topics))
        self._next = next(self._it, None)
        if self._next is None:
            return
        start_ns = self._next.log_time_ns + round(self.options.start_offset * 1e9)
        while self._next is not None and self._next.log_time_ns < start_ns:
            self._next = next(self._it, None)
        self._t_first_ns = start_ns
        self._wall0 = None

    def wait_for_subscribers(self, timeout_s: float, executor: Any = None) -> bool:
        """Wait up to ``timeout_s`` [s, wall] until every played topic has a subscriber; True if so.

        A subscriber that has just gone away may still be counted by discovery for a moment; the wait
        only guarantees that someone was listening.
        """
        deadline = time.monotonic() + timeout_s
        pubs = list(self._pubs.values()) + ([self._clock_pub] if self._clock_pub else [])
        while True:
            if all(p.get_subscription_count() > 0 for p in pubs):
                # the reader side may match a moment later than the writer side: let it settle
                settle = time.monotonic() + 0.25
                while time.monotonic() < settle:
                    if executor is not None:
                        executor.spin_once(timeout_sec=0.01)
                    else:
                        time.sleep(0.01)
                return True
            if time.monotonic() >= deadline:
                lonely = [p.topic_name for p in pubs if p.get_subscription_count() == 0]
                self.get_logger().warning(f"no subscriber after {timeout_s:g} s on {', '.join(lonely)}; "
                                          "playing anyway")
                return False
            if executor is not None:
                executor.spin_once(timeout_sec=0.01)
            else:
                time.sleep(0.01)

    def type_conflicts(self) -> list[str]:
        """Played topics that the graph already knows with another type (e.g. a wrong remapping).

        Best effort: only endpoints discovered so far are seen. Each entry names the topic, the bag's
        type and the graph's types.
        """
        known = dict(self.get_topic_names_and_types())
        out = []
        pubs = dict(self._pubs)
        if self._clock_pub is not None:
            pubs[CLOCK_TOPIC] = self._clock_pub
        for topic, pub in pubs.items():
            name = pub.topic_name  # after remapping
            want = "rosgraph_msgs/msg/Clock" if topic == CLOCK_TOPIC else self.bag.topics[topic].msgtype
            others = [t for t in known.get(name, []) if t != want]
            if others:
                out.append(f"{name} ({want} in the bag, {', '.join(others)} in the graph)")
        return out

    def _publish_clock(self, t_ns: int) -> None:
        if self._clock_pub is None:
            return
        msg = Clock()
        msg.clock = Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
        self._clock_pub.publish(msg)
        self._last_clock_ns = t_ns

    def bag_time_ns(self, now: float) -> int | None:
        """The bag time [ns] that wall time ``now`` [s] corresponds to (None before the start)."""
        if self._wall0 is None or self._t_first_ns is None:
            return None
        return self._t_first_ns + round((now - self._wall0) * self.options.rate * 1e9)

    def drain(self, timeout_s: float = 2.0) -> bool:
        """After the last message: bounded wait for reliable subscribers' acknowledgements."""
        pubs = list(self._pubs.values()) + ([self._clock_pub] if self._clock_pub else [])
        return _drain_publishers(pubs, timeout_s)

    def poll(self, now: float) -> float | None:
        """Publish what is due at wall time ``now`` [s]; seconds until the next message, None at the end."""
        if self._wall0 is None:
            self._wall0 = now
        rate = self.options.rate
        while self._next is not None:
            due = self._wall0 + (self._next.log_time_ns - self._t_first_ns) / 1e9 / rate
            if due > now:
                break
            msg = self._next
            if self._clock_pub is not None and (self._last_clock_ns is None
                                                or msg.log_time_ns != self._last_clock_ns):
                self._publish_clock(msg.log_time_ns)
            self._pubs[msg.topic].publish(msg.data)
            self.published += 1
            self._next = next(self._it, None)
        if self._next is None:
            if self.bag.truncated and not self._warned_truncated:
                self._warned_truncated = True
                self.get_logger().warning(f"{self.bag.path}: bag is truncated (recorder killed?); "
                                          "played up to the last complete chunk")
            if self.options.loop and self.published:
                self.loops += 1
                self._restart()
                return 0.0
            return None
        wait = self._wall0 + (self._next.log_time_ns - self._t_first_ns) / 1e9 / rate - now
        if self._clock_pub is not None:
            period = 1.0 / (self.options.clock_hz * rate)  # wall seconds per clock tick
            if wait > period:
                t_bag = self.bag_time_ns(now)
                if self._last_clock_ns is None or t_bag - self._last_clock_ns >= 1e9 / self.options.clock_hz:
                    self._publish_clock(t_bag)
                wait = period
        return max(wait, 0.0)


def _drain_publishers(pubs: list[Any], timeout_s: float) -> bool:
    """Wait (bounded) until reliable subscribers acknowledged every sample, so exiting loses none."""
    from rclpy.duration import Duration

    end = time.monotonic() + timeout_s
    ok = True
    for pub in pubs:
        left = max(end - time.monotonic(), 0.0)
        ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
    return ok


def play(options: PlayOptions, *, context: Any = None, deadline_s: float | None = None,
         clock: Any = time.monotonic) -> int:
    """Run a whole playback in this process (rclpy must be initialised on ``context``); message count.

    ``deadline_s`` bounds the wall time (None: until the bag ends, or forever with ``loop``).
    """
    node = BagPlayer(options, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        if options.wait_s > 0:
            node.wait_for_subscribers(options.wait_s, executor)
        clash = node.type_conflicts()
        if clash:
            raise BagError(f"topic type mismatch: {'; '.join(clash)}")
        t_end = None if deadline_s is None else clock() + deadline_s
        node.get_logger().info(f"playing {node.bag.path}: {len(node.played_topics)} topic(s) at rate "
                               f"{options.rate:g}{' with /clock' if options.clock else ''}")
        while True:
            now = clock()
            if t_end is not None and now >= t_end:
                break
            wait = node.poll(now)
            if wait is None:
                break
            if t_end is not None:
                wait = min(wait, max(t_end - now, 0.0))
            executor.spin_once(timeout_sec=min(wait, 0.05))
        node.drain()
        node.get_logger().info(f"played {node.published} message(s)")
        return node.published
    finally:
        executor.remove_node(node)
        node.destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """``player BAG [--rate R] [--loop] [--topics ...] [--clock] [--start-offset S] [--ros-args ...]``."""
    argv = list(sys.argv if args is None else args)
    from rclpy.utilities import remove_ros_args

    parser = argparse.ArgumentParser(prog="player", description="Play a rosbag2 MCAP bag (ros2 bag play).")
    add_arguments(parser)
    ns = parser.parse_args(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    try:
        play(options_from_args(ns))
        return 0
    except CompactorError as err:
        print(f"player: error: {err}", file=sys.stderr)
        return err.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
