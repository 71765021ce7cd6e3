"""Read rosbag2 MCAP bags (a ``.mcap`` file or a bag directory) without rclpy (spec/ros2.md §9–§10).

Records are read linearly with ``mcap``'s stream reader and CDR is decoded with ``mcap_ros2``. So a bag
whose writer crashed (no summary section, possibly a cut-off last chunk) is still read from the messages
that are there, with a warning. Stamps come from ``header.stamp``; IMU ``linear_acceleration`` is returned
as recorded (REP-145: z includes +g). :meth:`ImuSeries.uniform` puts a series on a uniform grid and reports
rate, jitter, gaps, out-of-order stamps and duplicates.
"""

from __future__ import annotations

import logging
import struct
from array import array
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.records import Channel, Footer, Message, Schema, Statistics
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap_ros2.decoder import DecoderFactory

from compactor_ros.errors import BagError

__all__ = [
    "IMU_TYPE",
    "JOINT_STATE_TYPE",
    "BagScan",
    "ImuSeries",
    "JointStateSeries",
    "UniformSeries",
    "bag_files",
    "iter_messages",
    "iter_raw",
    "list_topics",
    "read_imu",
    "read_joint_state",
]

log = logging.getLogger(__name__)

IMU_TYPE = "sensor_msgs/msg/Imu"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
#: An interval longer than this many median sample periods is reported as a gap.
GAP_FACTOR = 1.5
#: Stamps are taken as uniform (used as recorded, no resampling) when every interval is within this
#: fraction of the median interval (plus 2 ns for nanosecond rounding).
UNIFORM_TOL = 1e-3
_MAGIC = b"\x89MCAP0\r\n"


# --- file level ------------------------------------------------------------------------------------------
def bag_files(path: str | Path) -> list[Path]:
    """The ``.mcap`` files of a bag: the file itself, or a directory's files (metadata.yaml order)."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    if p.is_file():
        return [p]
    meta = p / "metadata.yaml"
    files: list[Path] = []
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text()) or {}
            rel = info["rosbag2_bagfile_information"].get("relative_file_paths") or []
        except (yaml.YAMLError, KeyError, TypeError, AttributeError):
            raise BagError(f"{meta}: not a rosbag2 metadata file") from None
        ident = info["rosbag2_bagfile_information"].get("storage_identifier", "mcap")
        if ident != "mcap":
            raise BagError(f"{p}: storage '{ident}' is not supported (only mcap)")
        files = [p / r for r in rel if (p / r).is_file()]
    if not files:
        files = sorted(p.glob("*.mcap"))
    if not files:
        raise BagError(f"{p}: bag directory contains no .mcap file")
    return files


@dataclass
class BagScan:
    """What a linear read of a bag found: per-topic types and counts, and warnings (truncation)."""

    path: Path
    topics: dict[str, str] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    complete: bool = True


def _records(path: Path, scan: BagScan) -> Iterator[tuple[Channel, Schema | None, Message]]:
    """Messages of one ``.mcap`` file in file order; tolerate a missing summary / cut-off tail."""
    try:
        fh = path.open("rb")
    except OSError as exc:
        raise BagError(f"{path}: cannot open ({exc.strerror})") from None
    with fh:
        head = fh.read(len(_MAGIC))
        if head != _MAGIC:
            raise BagError(f"{path}: not an MCAP file (bad magic bytes)")
        fh.seek(0)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        n_msgs = 0
        per_channel: dict[int, int] = {}
        stats: Statistics | None = None
        footer = False
        reader = StreamReader(fh, validate_crcs=True, record_size_limit=1 << 31)
        try:
            for rec in reader.records:
                if isinstance(rec, Message):
                    ch = channels.get(rec.channel_id)
                    if ch is None:
                        raise BagError(f"{path}: corrupt bag (message on unknown channel {rec.channel_id})")
                    n_msgs += 1
                    per_channel[rec.channel_id] = per_channel.get(rec.channel_id, 0) + 1
                    yield ch, schemas.get(ch.schema_id), rec
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                    sc = schemas.get(rec.schema_id)
                    scan.topics.setdefault(rec.topic, sc.name if sc is not None else "")
                elif isinstance(rec, Statistics):
                    stats = rec
                elif isinstance(rec, Footer):
                    footer = True
        except InvalidMagic:
            if not footer:
                raise BagError(f"{path}: not an MCAP file (bad magic bytes)") from None
        except (EndOfFile, struct.error):
            scan.complete = False
            if fh.tell() < path.stat().st_size:  # ran short inside a chunk, not at the end of the file
                raise BagError(f"{path}: corrupt bag (a record inside a chunk is cut short)") from None
            if n_msgs == 0:
                raise BagError(f"{path}: truncated bag: no complete message could be read") from None
            scan.warnings.append(
                f"{path.name}: bag is truncated (no summary section; writer crashed?): "
                f"analysed the {n_msgs} messages read before the cut")
        except CRCValidationError:
            raise BagError(f"{path}: corrupt bag (CRC mismatch in a chunk)") from None
        except McapError as exc:
            raise BagError(f"{path}: corrupt bag ({exc})") from None
        except (ValueError, KeyError, UnicodeDecodeError, MemoryError, OverflowError) as exc:
            raise BagError(f"{path}: corrupt bag ({type(exc).__name__}: {exc})") from None
        except Exception as exc:  # decompression libraries raise their own error types
            if type(exc).__module__.split(".")[0] in {"zstandard", "lz4", "backports"}:
                raise BagError(f"{path}: corrupt bag (chunk decompression failed: {exc})") from None
            raise
        if stats is not None:  # a complete file: its statistics must match what was read
            for cid, count in stats.channel_message_counts.items():
                if per_channel.get(cid, 0) != count:
                    topic = channels[cid].topic if cid in channels else f"channel {cid}"
                    raise BagError(f"{path}: corrupt bag ({per_channel.get(cid, 0)} messages readable on "
                                   f"{topic}, the bag's statistics record says {count})")


def _scan_messages(path: str | Path, topics: Iterable[str] | None,
                   scan: BagScan) -> Iterator[tuple[str, str, int, int, Schema | None, Channel, bytes]]:
    want = None if topics is None else set(topics)
    for f in bag_files(path):
        for ch, sc, msg in _records(f, scan):
            scan.counts[ch.topic] = scan.counts.get(ch.topic, 0) + 1
            if want is None or ch.topic in want:
                yield ch.topic, (sc.name if sc else ""), msg.log_time, msg.publish_time, sc, ch, msg.data
    for w in scan.warnings:
        log.warning(w)


def iter_messages(path: str | Path, topics: Iterable[str] | None = None,
                  ) -> Iterator[tuple[str, str, int, Any]]:
    """Yield ``(topic, type, log_time_ns, decoded)`` for every message (of ``topics``) in file order.

    ``decoded`` is an ``mcap_ros2`` dynamic message (attribute access, e.g. ``m.header.stamp.sec``).
    Raises :class:`BagError` for unreadable bags; a truncated tail only logs a warning.
    """
    factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    scan = BagScan(Path(path))
    for topic, typ, log_ns, _pub, sc, ch, data in _scan_messages(path, topics, scan):
        dec = decoders.get(ch.id)
        if dec is None:
            try:
                dec = factory.decoder_for(ch.message_encoding, sc)
            except Exception as exc:
                raise BagError(f"{path}: cannot decode topic {topic} ({typ}): {exc}") from None
            if dec is None:
                raise BagError(f"{path}: topic {topic}: unsupported encoding '{ch.message_encoding}' "
                               f"(expected cdr with a ros2msg schema)")
            decoders[ch.id] = dec
        try:
            yield topic, typ, log_ns, dec(data)
        except Exception as exc:
            raise BagError(f"{path}: corrupt message on {topic} ({type(exc).__name__})") from None


def iter_raw(path: str | Path, topics: Iterable[str] | None = None,
             ) -> Iterator[tuple[str, str, int, int, bytes]]:
    """Yield ``(topic, type, log_time_ns, publish_time_ns, cdr_bytes)`` in file order, without decoding.

    For players that republish serialized messages; same errors and warnings as :func:`iter_messages`.
    """
    scan = BagScan(Path(path))
    for topic, typ, log_ns, pub_ns, _sc, _ch, data in _scan_messages(path, topics, scan):
        yield topic, typ, log_ns, pub_ns, bytes(data)


def list_topics(path: str | Path) -> dict[str, str]:
    """``{topic: type}`` of a bag (all its files), read linearly."""
    scan = BagScan(Path(path))
    for _ in _scan_messages(path, (), scan):
        pass
    return dict(scan.topics)


class _ImuHead:
    """The fields of an Imu that analysis needs, parsed straight from CDR (see :func:`_imu_fast`)."""

    __slots__ = ("frame_id", "nanosec", "sec", "x", "y", "z")

    def __init__(self, sec: int, nanosec: int, frame_id: str, x: float, y: float, z: float) -> None:
        self.sec, self.nanosec, self.frame_id = sec, nanosec, frame_id
        self.x, self.y, self.z = x, y, z


def _imu_fast(data: bytes) -> _ImuHead | None:
    """Stamp, frame_id and linear_acceleration of a CDR ``sensor_msgs/msg/Imu``; None if not plain CDR.

    Layout (XCDR1, alignment relative to the body after the 4-byte encapsulation header): int32 sec,
    uint32 nanosec, uint32 length + frame_id bytes (NUL included), pad to 8, then 4 + 9 + 3 + 9 doubles
    (orientation, its covariance, angular_velocity, its covariance) before linear_acceleration (3 doubles)
    and its covariance (9). 10× faster than the generic decoder; test_bag_reader compares the two.
    """
    if len(data) < 16 or data[0] != 0 or data[1] not in (0, 1):
        return None
    e = "<" if data[1] == 1 else ">"
    sec, nsec, slen = struct.unpack_from(e + "iII", data, 4)
    p = 12 + slen
    p += -p % 8
    la = 4 + p + 8 * (4 + 9 + 3 + 9)
    if slen < 1 or len(data) < la + 8 * (3 + 9):
        return None
    x, y, z = struct.unpack_from(e + "3d", data, la)
    frame = data[16:16 + slen - 1].decode("utf-8", "replace")
    return _ImuHead(sec, nsec, frame, x, y, z)


def _collect(path: str | Path, topic: str, expected: str, sink: Any, fast: Any = None) -> tuple[int, BagScan]:
    """Decode all messages of ``topic`` into ``sink(msg, log_ns, pub_ns)``; returns (count, scan).

    Checks: the topic exists (else the message lists the bag's topics), has the right type, is not empty.
    ``fast(data)`` may parse a message directly (returning None to fall back to the generic decoder).
    """
    scan = BagScan(Path(path))
    n = 0
    factory = DecoderFactory()
    dec = None
    for _t, typ, log_ns, pub_ns, sc, ch, data in _scan_messages(path, [topic], scan):
        if typ != expected:
            raise BagError(f"{path}: topic {topic} has type {typ or '(no schema)'}, expected {expected}")
        m = fast(data) if fast is not None and ch.message_encoding == "cdr" else None
        if m is None:
            if dec is None:
                try:
                    dec = factory.decoder_for(ch.message_encoding, sc)
                except Exception as exc:
                    raise BagError(f"{path}: cannot decode topic {topic}: {exc}") from None
                if dec is None:
                    raise BagError(f"{path}: topic {topic}: unsupported encoding '{ch.message_encoding}'")
            try:
                m = dec(data)
            except Exception as exc:
                raise BagError(f"{path}: corrupt message on {topic} ({type(exc).__name__})") from None
        sink(m, log_ns, pub_ns)
        n += 1
    if topic not in scan.topics:
        have = ", ".join(f"{t} ({ty})" for t, ty in sorted(scan.topics.items())) or "none"
        raise BagError(f"{path}: topic {topic} not found; topics in the bag: {have}")
    if scan.topics[topic] != expected:
        raise BagError(f"{path}: topic {topic} has type {scan.topics[topic] or '(no schema)'}, "
                       f"expected {expected}")
    if n == 0:
        raise BagError(f"{path}: topic {topic} ({expected}) has no messages")
    return n, scan


# --- series --------------------------------------------------------------------------------------------
@dataclass
class UniformSeries:
    """Channels on the uniform grid t = k/fs_hz (k = 0 … n−1, seconds from the first stamp)."""

    fs_hz: float
    channels: dict[str, np.ndarray]
    resampled: bool
    median_dt_s: float
    jitter_std_s: float
    jitter_max_s: float
    gaps: list[tuple[float, float]]   # (start [s from first stamp], length [s])
    method: str

    @property
    def n(self) -> int:
        return len(next(iter(self.channels.values())))

    @property
    def t(self) -> np.ndarray:
        """Grid times [s] from the first stamp."""
        return np.arange(self.n) / self.fs_hz

    def report(self) -> dict[str, Any]:
        """JSON-able description of the timing."""
        return {"fs_hz": self.fs_hz, "resampled": self.resampled, "resample_method": self.method,
                "median_dt_s": self.median_dt_s, "jitter_std_s": self.jitter_std_s,
                "jitter_max_s": self.jitter_max_s,
                "gaps": [{"start_s": a, "length_s": b} for a, b in self.gaps]}


def _uniform(t: np.ndarray, channels: dict[str, np.ndarray], fs: float | None) -> UniformSeries:
    if t.size < 2:
        raise BagError(f"need at least 2 samples with distinct stamps, got {t.size}")
    dt = np.diff(t)
    med = float(np.median(dt))
    dev = np.abs(dt - med)
    gaps = [(float(t[i]), float(dt[i])) for i in np.flatnonzero(dt > GAP_FACTOR * med)]
    uniform = bool(np.all(dev <= UNIFORM_TOL * med + 2e-9))
    ok = dt <= GAP_FACTOR * med  # intervals that are not gaps: jitter statistics and nominal rate
    jit_std, jit_max = float(np.std(dt[ok])), float(np.max(dev[ok]))
    if fs is None and uniform:
        rate = (t.size - 1) / float(t[-1] - t[0])
        return UniformSeries(rate, channels, False, med, jit_std, jit_max, gaps, "none (stamps uniform)")
    # nominal rate: mean of the intervals that are not gaps. With jittered stamps this is far less noisy
    # than 1/median (the intervals telescope: (span − gap lengths) / count).
    rate = float(fs) if fs is not None else 1.0 / float(np.mean(dt[ok]))
    n = int(np.floor((t[-1] - t[0]) * rate + 1e-9)) + 1
    grid = t[0] + np.arange(n) / rate
    out = {k: np.interp(grid, t, v) for k, v in channels.items()}
    return UniformSeries(rate, out, True, med, jit_std, jit_max, gaps,
                         "linear interpolation onto the mean non-gap interval")


def _stamps(stamp_ns: np.ndarray, log_ns: np.ndarray, warnings: list[str], topic: str) -> np.ndarray:
    if np.all(stamp_ns == 0):
        warnings.append(f"{topic}: header.stamp is zero in every message; using the bag's log time")
        return log_ns.copy()
    return stamp_ns


def _order(stamp_ns: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Indices sorting the stamps with duplicates dropped (first kept), #out-of-order, #duplicates."""
    out_of_order = int(np.count_nonzero(np.diff(stamp_ns) < 0))
    idx = np.argsort(stamp_ns, kind="stable")
    s = stamp_ns[idx]
    keep = np.concatenate([[True], np.diff(s) != 0])
    return idx[keep], out_of_order, int(np.count_nonzero(~keep))


@dataclass
class ImuSeries:
    """``sensor_msgs/msg/Imu`` samples of one topic, sorted by ``header.stamp``, duplicates dropped.

    ``t`` [s] from the first stamp (``stamp0_ns``); ``ax``, ``ay``, ``az`` [m/s²] linear acceleration as
    recorded (gravity included on z, REP-145); ``log_time`` / ``publish_time`` [s] on the same origin.
    """

    path: str
    topic: str
    frame_id: str
    stamp0_ns: int
    t: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    az: np.ndarray
    log_time: np.ndarray
    publish_time: np.ndarray
    count: int                # messages read (before dropping duplicates)
    out_of_order: int         # stamps earlier than their predecessor, in file order
    duplicates: int           # repeated stamps dropped
    warnings: list[str] = field(default_factory=list)
    bag_topics: dict[str, str] = field(default_factory=dict)  # every topic of the bag: type

    def uniform(self, fs: float | None = None) -> UniformSeries:
        """Channels ``ax``, ``ay``, ``az`` on a uniform grid (nominal rate unless ``fs`` [Hz] is given).

        Uniform stamps are used as recorded; otherwise the signal is linearly interpolated onto
        t = k/rate from the first stamp, rate = 1/(mean of the intervals that are not gaps).
        """
        return _uniform(self.t, {"ax": self.ax, "ay": self.ay, "az": self.az}, fs)

    def report(self) -> dict[str, Any]:
        return {"topic": self.topic, "frame_id": self.frame_id, "messages": self.count,
                "out_of_order": self.out_of_order, "duplicates": self.duplicates,
                "span_s": float(self.t[-1] - self.t[0]) if self.t.size else 0.0,
                "warnings": list(self.warnings)}


def read_imu(path: str | Path, topic: str = "/seat/imu", *, fast: bool = True) -> ImuSeries:
    """All ``sensor_msgs/msg/Imu`` messages of ``topic`` in a bag, time from ``header.stamp``.

    ``fast`` parses the needed fields straight from the CDR bytes; False uses mcap_ros2's decoder.

    Raises :class:`BagError` naming the file for: not MCAP, truncated before any message, corrupt,
    missing topic (the message lists the topics that exist), wrong type, empty topic.
    """
    cols = {k: array("q") for k in ("stamp", "log", "pub")}
    xyz = array("d")
    frames: list[str] = []

    def sink(m: Any, log_ns: int, pub_ns: int) -> None:  # compact storage: ~48 bytes per message
        if not isinstance(m, _ImuHead):
            m = _ImuHead(m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id,
                         m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z)
        if not frames:
            frames.append(str(m.frame_id))
        cols["stamp"].append(m.sec * 1_000_000_000 + m.nanosec)
        cols["log"].append(log_ns)
        cols["pub"].append(pub_ns)
        xyz.extend((m.x, m.y, m.z))

    n, scan = _collect(path, topic, IMU_TYPE, sink, _imu_fast if fast else None)
    stamp = np.frombuffer(cols["stamp"], dtype=np.int64).copy()
    acc = np.frombuffer(xyz, dtype=float).reshape(n, 3).copy()
    pubs = np.frombuffer(cols["pub"], dtype=np.int64)
    logs = np.frombuffer(cols["log"], dtype=np.int64)
    if not np.all(np.isfinite(acc)):
        bad = int(np.count_nonzero(~np.isfinite(acc).all(axis=1)))
        raise BagError(f"{path}: topic {topic}: {bad} messages with NaN/infinite linear_acceleration")
    log_ns = logs
    warns = list(scan.warnings)
    stamp = _stamps(stamp, log_ns, warns, topic)
    idx, ooo, dup = _order(stamp)
    if ooo:
        warns.append(f"{topic}: {ooo} out-of-order stamps (sorted)")
    if dup:
        warns.append(f"{topic}: {dup} duplicate stamps (first kept)")
    s0 = int(stamp[idx[0]])
    return ImuSeries(
        path=str(path), topic=topic, frame_id=frames[0], stamp0_ns=s0,
        t=(stamp[idx] - s0) * 1e-9, ax=acc[idx, 0], ay=acc[idx, 1], az=acc[idx, 2],
        log_time=(log_ns[idx] - s0) * 1e-9, publish_time=(pubs[idx] - s0) * 1e-9,
        count=n, out_of_order=ooo, duplicates=dup, warnings=warns, bag_topics=dict(scan.topics),
    )


@dataclass
class JointStateSeries:
    """``sensor_msgs/msg/JointState`` samples sorted by stamp: arrays (n, joints), NaN where absent."""

    path: str
    topic: str
    names: list[str]
    stamp0_ns: int
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    log_time: np.ndarray
    count: int
    out_of_order: int
    duplicates: int
    warnings: list[str] = field(default_factory=list)

    def joint(self, name: str) -> dict[str, np.ndarray]:
        """``{"position", "velocity", "effort"}`` of one joint."""
        if name not in self.names:
            have = ', '.join(self.names)
            raise BagError(f"{self.path}: joint '{name}' not on {self.topic} (joints: {have})")
        j = self.names.index(name)
        return {"position": self.position[:, j], "velocity": self.velocity[:, j], "effort": self.effort[:, j]}


def read_joint_state(path: str | Path, topic: str = "/seat/suspension") -> JointStateSeries:
    """All ``sensor_msgs/msg/JointState`` messages of ``topic``; joints matched by name."""
    msgs: list[Any] = []
    logs: list[int] = []

    def sink(m: Any, log_ns: int, _pub_ns: int) -> None:
        msgs.append(m)
        logs.append(log_ns)

    _n, scan = _collect(path, topic, JOINT_STATE_TYPE, sink)
    names: list[str] = []
    for m in msgs:
        for nm in m.name:
            if nm not in names:
                names.append(str(nm))
    n, k = len(msgs), len(names)
    arrs = {f: np.full((n, k), np.nan) for f in ("position", "velocity", "effort")}
    for i, m in enumerate(msgs):
        for f, arr in arrs.items():
            vals = list(getattr(m, f))
            for j, nm in enumerate(m.name[: len(vals)]):
                arr[i, names.index(nm)] = vals[j]
    stamp = np.fromiter((m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs),
                        dtype=np.int64, count=n)
    log_ns = np.asarray(logs, dtype=np.int64)
    warns = list(scan.warnings)
    stamp = _stamps(stamp, log_ns, warns, topic)
    idx, ooo, dup = _order(stamp)
    s0 = int(stamp[idx[0]])
    return JointStateSeries(path=str(path), topic=topic, names=names, stamp0_ns=s0,
                            t=(stamp[idx] - s0) * 1e-9, position=arrs["position"][idx],
                            velocity=arrs["velocity"][idx], effort=arrs["effort"][idx],
                            log_time=(log_ns[idx] - s0) * 1e-9, count=n, out_of_order=ooo,
                            duplicates=dup, warnings=warns)
