"""rosbag2 storage without rclpy: which files a bag has and their raw messages, MCAP or sqlite3.

Storage is recognised by each file's first bytes: MCAP (any chunk compression: none, zstd, lz4) and
sqlite3 (``.db3``); rosbag2's own compression (``compression_mode: file`` in metadata.yaml, or a bare
``.mcap.zstd`` / ``.db3.zstd`` file) is undone into a temporary file, ``compression_mode: message``
per message. MCAP records are read linearly, so a bag whose writer crashed (no summary section, possibly
a cut-off last chunk) is still read from the messages that are there, with a warning. sqlite3 files are
read with the standard library (schema versions 1-4, a write-ahead log included). Decoding and the
series live in :mod:`compactor_ros.bag.reader`. Every failure is a :class:`~compactor_ros.errors.BagError`
whose message names the file.
"""

from __future__ import annotations

import contextlib
import heapq
import logging
import sqlite3
import struct
import tempfile
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Chunk, Schema, Statistics
from mcap.stream_reader import CRCValidationError

from compactor_ros.errors import BagError

__all__ = ["STORAGE_IDS", "BagScan", "TopicInfo", "bag_files", "scan_messages", "topic_info"]

log = logging.getLogger(__name__)

#: rosbag2 ``storage_identifier`` values this reader supports.
STORAGE_IDS = ("mcap", "sqlite3")
_MAGIC = b"\x89MCAP0\r\n"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
_SUFFIXES = (".mcap", ".db3", ".mcap.zstd", ".db3.zstd")


# --- file level ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _File:
    """One storage file of a bag: where, which storage, which rosbag2 compression."""

    path: Path
    storage: str          # "mcap" | "sqlite3"
    zstd_file: bool       # the whole file is zstd-compressed (compression_mode: file)
    zstd_messages: bool   # each message is zstd-compressed (compression_mode: message)


def _sniff(path: Path) -> tuple[str, bool]:
    """(storage, zstd-compressed file) from the first bytes; BagError naming the file otherwise."""
    try:
        with path.open("rb") as fh:
            head = fh.read(16)
            zstd_file = head.startswith(_ZSTD_MAGIC)
            if zstd_file:
                import zstandard

                fh.seek(0)
                try:
                    head = zstandard.ZstdDecompressor().stream_reader(fh).read(16)
                except zstandard.ZstdError as exc:
                    raise BagError(f"{path}: corrupt zstd-compressed bag file ({exc})") from None
    except OSError as exc:
        raise BagError(f"{path}: cannot open ({exc.strerror})") from None
    if head.startswith(_MAGIC):
        return "mcap", zstd_file
    if head.startswith(_SQLITE_MAGIC):
        return "sqlite3", zstd_file
    name = path.name.lower().removesuffix(".zstd")
    if name.endswith(".mcap"):
        raise BagError(f"{path}: not an MCAP file (bad magic bytes)")
    if name.endswith(".db3"):
        raise BagError(f"{path}: not an sqlite3 database (bad header)")
    raise BagError(f"{path}: not a rosbag2 storage file (neither MCAP nor sqlite3)")


def _layout(path: str | Path) -> list[_File]:
    """The storage files of a bag: the file itself, or a directory's files (metadata.yaml order)."""
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    if p.is_file():
        storage, zf = _sniff(p)
        return [_File(p, storage, zf, False)]
    meta = p / "metadata.yaml"
    files: list[Path] = []
    per_message = False
    if meta.is_file():
        try:
            info = (yaml.safe_load(meta.read_text()) or {})["rosbag2_bagfile_information"]
            rel = info.get("relative_file_paths") or []
            ident = info.get("storage_identifier", "")
            mode = str(info.get("compression_mode") or "").lower()
            fmt = str(info.get("compression_format") or "").lower()
            files = [p / Path(str(r)).name for r in rel]
        except (yaml.YAMLError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
            raise BagError(f"{meta}: not a rosbag2 metadata file") from None
        if ident and ident not in STORAGE_IDS:
            raise BagError(f"{p}: storage '{ident}' is not supported ({', '.join(STORAGE_IDS)})")
        if mode not in ("", "none", "file", "message"):
            raise BagError(f"{meta}: compression_mode '{mode}' is not supported (none, file, message)")
        if mode in ("file", "message") and fmt != "zstd":
            raise BagError(f"{meta}: compression_format '{fmt}' is not supported (zstd)")
        per_message = mode == "message"
        files = [f for f in files if f.is_file()]
    if not files:
        files = sorted(f for f in p.iterdir() if f.is_file() and f.name.lower().endswith(_SUFFIXES))
    if not files:
        raise BagError(f"{p}: bag directory contains no .mcap or .db3 file")
    out = []
    for f in files:
        storage, zf = _sniff(f)
        out.append(_File(f, storage, zf, per_message))
    return out


def bag_files(path: str | Path) -> list[Path]:
    """The storage files (``.mcap``, ``.db3``, possibly ``.zstd``) of a bag, in metadata.yaml order."""
    return [f.path for f in _layout(path)]


@contextlib.contextmanager
def _plain(f: _File) -> Iterator[Path]:
    """The file's path, or a temporary decompressed copy of a zstd-compressed file."""
    if not f.zstd_file:
        yield f.path
        return
    import zstandard

    with tempfile.TemporaryDirectory(prefix="compactor_bag_") as d:
        out = Path(d) / f.path.name.removesuffix(".zstd")
        try:
            with f.path.open("rb") as src, out.open("wb") as dst:
                zstandard.ZstdDecompressor().copy_stream(src, dst)
        except zstandard.ZstdError as exc:
            raise BagError(f"{f.path}: corrupt zstd-compressed bag file ({exc})") from None
        except OSError as exc:
            raise BagError(f"{f.path}: cannot decompress ({exc.strerror})") from None
        yield out


@dataclass
class BagScan:
    """What a read of a bag found: per-topic types and counts, and warnings (truncation)."""

    path: Path
    topics: dict[str, str] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    complete: bool = True


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic: name, ``pkg/msg/Type``, serialization, offered QoS (rosbag2 YAML, may be empty),
    message count (-1: unknown, e.g. an MCAP file without summary)."""

    name: str
    msgtype: str
    encoding: str
    qos_yaml: str
    count: int


#: One message as the storage readers yield it: topic, type, log time, publish time, schema, channel, CDR.
_Item = tuple[str, str, int, int, Schema | None, Channel, bytes]


# --- MCAP ----------------------------------------------------------------------------------------------
_REC = struct.Struct("<BQ")        # opcode, record length
_MSG = struct.Struct("<HIQQ")      # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, uncompressed CRC, compression length
_U64 = struct.Struct("<Q")
_U32 = struct.Struct("<I")
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06
_OP_STATISTICS, _OP_DATA_END = 0x0B, 0x0F
_RECORD_LIMIT = 1 << 31


def _chunk_bytes(chunk: Chunk) -> bytes:
    """The chunk's records, decompressed and CRC-checked (CRCValidationError on a mismatch)."""
    if chunk.compression == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise McapError(f"unsupported chunk compression '{chunk.compression}'")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CRCValidationError(chunk.uncompressed_crc, zlib.crc32(data), chunk)
    return data


def _chunk_starts(fh: Any) -> list[int] | None:
    """Per chunk in file order: the earliest log time of it and every later chunk (from the summary)."""
    from mcap.reader import SeekingReader

    try:
        summary = SeekingReader(fh).get_summary()
    except Exception:  # no footer / summary: the writer was killed
        return None
    finally:
        fh.seek(0)
    if summary is None or not summary.chunk_indexes:
        return None
    starts = [c.message_start_time for c in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)]
    for i in range(len(starts) - 2, -1, -1):
        starts[i] = min(starts[i], starts[i + 1])
    return starts


def _chunk_record(body: bytes) -> Chunk:
    """A Chunk record from its body (the records stay compressed until :func:`_chunk_bytes`)."""
    start, end, size, crc, n = _CHUNK_HEAD.unpack_from(body, 0)
    compression = body[32:32 + n].decode()
    (length,) = _U64.unpack_from(body, 32 + n)
    data = body[40 + n:40 + n + length]
    if len(data) < length:
        raise EndOfFile()
    return Chunk(compression=compression, data=data, message_end_time=end, message_start_time=start,
                 uncompressed_crc=crc, uncompressed_size=size)


def _read(rec_type: Any, body: bytes) -> Any:
    return rec_type.read(ReadDataStream(BytesIO(body)))


def _mcap_items(path: Path, scan: BagScan, want: set[str] | None, ordered: bool,
                label: Path) -> Iterator[_Item]:
    """Messages of one MCAP file: file order, or log-time order (``ordered``, exact when the file has a
    summary; otherwise chunks are taken to start in time order).

    One linear pass over the records (MCAP spec): chunk CRCs and the data-section CRC are checked, index
    records are skipped unparsed; a file that ends early is read up to its last complete record.
    """
    try:
        fh = path.open("rb")
    except OSError as exc:
        raise BagError(f"{label}: cannot open ({exc.strerror})") from None
    with fh:
        head = fh.read(len(_MAGIC))
        if head != _MAGIC:
            raise BagError(f"{label}: not an MCAP file (bad magic bytes)")
        size = path.stat().st_size
        starts = _chunk_starts(fh) if ordered else None
        fh.seek(len(_MAGIC))
        crc = zlib.crc32(head)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        per_channel: dict[int, int] = {}
        heap: list[tuple[int, int, _Item]] = []
        n_msgs = 0
        n_chunks = 0
        stats: Statistics | None = None

        def add_channel(ch: Channel) -> None:
            channels[ch.id] = ch
            sc = schemas.get(ch.schema_id)
            scan.topics.setdefault(ch.topic, sc.name if sc is not None else "")

        def item(cid: int, log_t: int, pub_t: int, data: bytes) -> _Item | None:
            nonlocal n_msgs
            ch = channels.get(cid)
            if ch is None:
                raise BagError(f"{label}: corrupt bag (message on unknown channel {cid})")
            n_msgs += 1
            per_channel[cid] = per_channel.get(cid, 0) + 1
            scan.counts[ch.topic] = scan.counts.get(ch.topic, 0) + 1
            if want is not None and ch.topic not in want:
                return None
            sc = schemas.get(ch.schema_id)
            return ch.topic, (sc.name if sc else ""), log_t, pub_t, sc, ch, data

        try:
            while True:
                rec_head = fh.read(9)
                if len(rec_head) < 9:
                    raise EndOfFile()
                op, length = _REC.unpack(rec_head)
                if length > _RECORD_LIMIT:
                    raise McapError(f"record of {length} bytes (opcode {op:#x})")
                body = fh.read(length)
                if len(body) < length:
                    raise EndOfFile()
                if op == _OP_DATA_END:
                    (want_crc,) = _U32.unpack_from(body, 0)
                    if want_crc not in (0, crc):
                        raise BagError(f"{label}: corrupt bag (CRC mismatch in the data section)")
                crc = zlib.crc32(body, zlib.crc32(rec_head, crc))
                if op == _OP_CHUNK:
                    chunk = _chunk_record(body)
                    if ordered:  # everything earlier than any chunk still to come is final
                        known = starts is not None and n_chunks < len(starts)
                        thr = starts[n_chunks] if known else chunk.message_start_time
                        while heap and heap[0][0] < thr:
                            yield heapq.heappop(heap)[2]
                    n_chunks += 1
                    try:
                        buf = _chunk_bytes(chunk)
                    except (CRCValidationError, McapError):
                        raise
                    except Exception as exc:  # the compression libraries raise their own error types
                        raise BagError(f"{label}: corrupt bag (chunk decompression failed: {exc})") from None
                    pos, end = 0, len(buf)
                    while pos < end:
                        op, length = _REC.unpack_from(buf, pos)
                        rec = pos + 9
                        pos = rec + length
                        if pos > end:
                            raise BagError(f"{label}: corrupt bag (a record inside a chunk is cut short)")
                        if op == _OP_MESSAGE:
                            cid, _seq, log_t, pub_t = _MSG.unpack_from(buf, rec)
                            it = item(cid, log_t, pub_t, buf[rec + 22:pos])
                            if it is None:
                                continue
                            if ordered:
                                heapq.heappush(heap, (log_t, n_msgs, it))
                            else:
                                yield it
                        elif op == _OP_CHANNEL:
                            add_channel(_read(Channel, buf[rec:pos]))
                        elif op == _OP_SCHEMA:
                            sc = _read(Schema, buf[rec:pos])
                            schemas[sc.id] = sc
                elif op == _OP_MESSAGE:
                    cid, _seq, log_t, pub_t = _MSG.unpack_from(body, 0)
                    it = item(cid, log_t, pub_t, body[22:])
                    if it is not None:
                        if ordered:
                            heapq.heappush(heap, (log_t, n_msgs, it))
                        else:
                            yield it
                elif op == _OP_SCHEMA:
                    sc = _read(Schema, body)
                    schemas[sc.id] = sc
                elif op == _OP_CHANNEL:
                    add_channel(_read(Channel, body))
                elif op == _OP_STATISTICS:
                    stats = _read(Statistics, body)
                elif op == _OP_FOOTER:
                    break
        except (EndOfFile, struct.error):
            scan.complete = False
            if fh.tell() < size:  # a length field points past its record, not the end of the file
                raise BagError(f"{label}: corrupt bag (a record is cut short)") from None
            if n_msgs == 0:
                raise BagError(f"{label}: truncated bag: no complete message could be read") from None
            scan.warnings.append(
                f"{label.name}: bag is truncated (no summary section; writer crashed?): "
                f"analysed the {n_msgs} messages read before the cut")
        except CRCValidationError:
            raise BagError(f"{label}: corrupt bag (CRC mismatch in a chunk)") from None
        except McapError as exc:
            raise BagError(f"{label}: corrupt bag ({exc})") from None
        except (ValueError, KeyError, UnicodeDecodeError, MemoryError, OverflowError) as exc:
            raise BagError(f"{label}: corrupt bag ({type(exc).__name__}: {exc})") from None
        while heap:
            yield heapq.heappop(heap)[2]
        if stats is not None and scan.complete:  # a complete file: its statistics must match what was read
            for cid, count in stats.channel_message_counts.items():
                if per_channel.get(cid, 0) != count:
                    topic = channels[cid].topic if cid in channels else f"channel {cid}"
                    raise BagError(f"{label}: corrupt bag ({per_channel.get(cid, 0)} messages readable on "
                                   f"{topic}, the bag's statistics record says {count})")


def _mcap_topics(path: Path, label: Path) -> dict[str, TopicInfo] | None:
    """Topics from the MCAP summary (None when the file has none: read it linearly instead)."""
    from mcap.reader import SeekingReader

    try:
        with path.open("rb") as fh:
            if fh.read(len(_MAGIC)) != _MAGIC:
                raise BagError(f"{label}: not an MCAP file (bad magic bytes)")
            fh.seek(0)
            summary = SeekingReader(fh).get_summary()
    except BagError:
        raise
    except Exception:
        return None
    if summary is None or not summary.channels:
        return None
    counts = summary.statistics.channel_message_counts if summary.statistics else {}
    out: dict[str, TopicInfo] = {}
    for cid, ch in sorted(summary.channels.items()):
        sc = summary.schemas.get(ch.schema_id)
        n = counts.get(cid, -1) if summary.statistics else -1
        _merge_topic(out, TopicInfo(ch.topic, sc.name if sc else "", ch.message_encoding,
                                    ch.metadata.get("offered_qos_profiles", ""), n), label)
    return out


# --- sqlite3 -------------------------------------------------------------------------------------------
class _Sqlite:
    """A rosbag2 sqlite3 storage file (schema versions 1-4), read only, with the standard library."""

    def __init__(self, path: Path, label: Path) -> None:
        self.label = label
        try:
            # immutable (no locks, works on read-only media) unless a write-ahead log holds data not yet
            # checkpointed into the file (a recorder in WAL mode that is running or was killed)
            wal = Path(str(path) + "-wal").is_file()
            query = "?mode=ro" if wal else "?mode=ro&immutable=1"
            self.con = sqlite3.connect(path.resolve().as_uri() + query, uri=True)
            tables = {r[0] for r in self.con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if not {"messages", "topics"} <= tables:
                raise BagError(f"{label}: not a rosbag2 sqlite3 bag (no messages/topics table)")
            cols = {r[1] for r in self.con.execute("PRAGMA table_info(topics)")}
            qos = "offered_qos_profiles" if "offered_qos_profiles" in cols else "''"
            rows = self.con.execute(f"SELECT id, name, type, serialization_format, {qos} FROM topics "
                                    "ORDER BY id").fetchall()
            defs: dict[str, tuple[str, str]] = {}
            if "message_definitions" in tables:
                for typ, enc, text in self.con.execute(
                        "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"):
                    defs[str(typ)] = (str(enc), str(text))
            self.counts = dict(self.con.execute("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id"))
        except sqlite3.Error as exc:
            self.close()
            raise BagError(f"{label}: corrupt or unreadable sqlite3 bag ({exc})") from None
        self.channels: dict[int, Channel] = {}
        self.schemas: dict[int, Schema] = {}
        for tid, name, typ, ser, qos_yaml in rows:
            enc, text = defs.get(str(typ), ("", ""))
            self.schemas[tid] = Schema(id=tid, name=str(typ), encoding=enc, data=text.encode())
            self.channels[tid] = Channel(id=tid, topic=str(name), message_encoding=str(ser), schema_id=tid,
                                         metadata={"offered_qos_profiles": str(qos_yaml or "")})

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.con.close()

    def topics(self) -> dict[str, TopicInfo]:
        out: dict[str, TopicInfo] = {}
        for tid, ch in self.channels.items():
            _merge_topic(out, TopicInfo(ch.topic, self.schemas[tid].name, ch.message_encoding,
                                        ch.metadata["offered_qos_profiles"], int(self.counts.get(tid, 0))),
                         self.label)
        return out

    def items(self, scan: BagScan, want: set[str] | None, ordered: bool, zstd_messages: bool
              ) -> Iterator[_Item]:
        for ch in self.channels.values():
            scan.topics.setdefault(ch.topic, self.schemas[ch.id].name)
        ids = [tid for tid, ch in self.channels.items() if want is None or ch.topic in want]
        for tid, ch in self.channels.items():
            scan.counts[ch.topic] = scan.counts.get(ch.topic, 0) + int(self.counts.get(tid, 0))
        if not ids:
            return
        unknown = set(self.counts) - set(self.channels)
        if unknown:
            raise BagError(f"{self.label}: corrupt bag (messages on unknown topic id {min(unknown)})")
        query = (f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN "
                 f"({','.join('?' * len(ids))}) ORDER BY {'timestamp, id' if ordered else 'id'}")
        dec = None
        if zstd_messages:
            import zstandard

            dec = zstandard.ZstdDecompressor()
        chans, schemas = self.channels, self.schemas
        try:
            for tid, ts, data in self.con.execute(query, ids):
                ch = chans[tid]
                if dec is not None:
                    data = dec.decompressobj().decompress(data)
                sc = schemas[tid]
                yield ch.topic, sc.name, ts, ts, sc, ch, bytes(data)
        except sqlite3.Error as exc:
            raise BagError(f"{self.label}: corrupt sqlite3 bag ({exc})") from None
        except Exception as exc:
            if type(exc).__module__.split(".")[0] == "zstandard":
                raise BagError(f"{self.label}: corrupt bag (message decompression failed: {exc})") from None
            raise


# --- bag level -----------------------------------------------------------------------------------------
def _merge_topic(out: dict[str, TopicInfo], info: TopicInfo, label: Path) -> None:
    old = out.get(info.name)
    if old is None:
        out[info.name] = info
        return
    if old.msgtype != info.msgtype:
        raise BagError(f"{label}: topic {info.name} recorded with two types ({old.msgtype}, {info.msgtype})")
    n = -1 if -1 in (old.count, info.count) else old.count + info.count
    out[info.name] = TopicInfo(info.name, old.msgtype, old.encoding, old.qos_yaml or info.qos_yaml, n)


def _file_items(f: _File, scan: BagScan, want: set[str] | None, ordered: bool) -> Iterator[_Item]:
    with _plain(f) as path:
        if f.storage == "sqlite3":
            db = _Sqlite(path, f.path)
            try:
                yield from db.items(scan, want, ordered, f.zstd_messages)
            finally:
                db.close()
            return
        if not f.zstd_messages:
            yield from _mcap_items(path, scan, want, ordered, f.path)
            return
        import zstandard

        dec = zstandard.ZstdDecompressor()
        for topic, typ, log_ns, pub_ns, sc, ch, data in _mcap_items(path, scan, want, ordered, f.path):
            try:
                data = dec.decompressobj().decompress(data)
            except zstandard.ZstdError as exc:
                raise BagError(f"{f.path}: corrupt bag (message decompression failed: {exc})") from None
            yield topic, typ, log_ns, pub_ns, sc, ch, data


def scan_messages(path: str | Path, topics: Iterable[str] | None, scan: BagScan, *,
                   ordered: bool = False, log_warnings: bool = True) -> Iterator[_Item]:
    """``(topic, type, log_ns, publish_ns, schema, channel, cdr)`` of every message (of ``topics``) of
    every file: file order, or log-time order across files (``ordered``). ``scan`` collects the topics,
    counts and warnings (logged at the end unless ``log_warnings`` is False)."""
    want = None if topics is None else set(topics)
    files = _layout(path)
    if ordered and len(files) > 1:
        yield from heapq.merge(*(_file_items(f, scan, want, True) for f in files), key=lambda m: m[2])
    else:
        for f in files:
            yield from _file_items(f, scan, want, ordered)
    if log_warnings:
        for w in scan.warnings:
            log.warning(w)


def topic_info(path: str | Path) -> dict[str, TopicInfo]:
    """``{topic: TopicInfo}`` of a bag (all its files): from the MCAP summary or the sqlite3 tables, or a
    linear read of an MCAP file without summary (message counts are then those read)."""
    out: dict[str, TopicInfo] = {}
    for f in _layout(path):
        with _plain(f) as p:
            if f.storage == "sqlite3":
                db = _Sqlite(p, f.path)
                try:
                    infos = db.topics()
                finally:
                    db.close()
            else:
                found = _mcap_topics(p, f.path)
                if found is None:
                    scan = BagScan(f.path)
                    qos: dict[str, tuple[str, str]] = {}
                    for _t, _ty, _l, _p, _sc, ch, _d in _mcap_items(p, scan, None, False, f.path):
                        qos.setdefault(ch.topic, (ch.message_encoding,
                                                  ch.metadata.get("offered_qos_profiles", "")))
                    infos = {t: TopicInfo(t, ty, *qos.get(t, ("cdr", "")), scan.counts.get(t, 0))
                             for t, ty in scan.topics.items()}
                else:
                    infos = found
        for info in infos.values():
            _merge_topic(out, info, f.path)
    return out
