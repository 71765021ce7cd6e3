"""A chunked MCAP file writer (the MCAP format specification, version 0), built for many small messages.

Byte for byte the file the ``mcap`` library's writer makes with its default options — header; schemas,
channels and messages inside chunks, each chunk followed by its message indexes; metadata records; data end;
a summary with the schemas, channels, statistics, chunk, attachment and metadata indexes and the summary
offsets; footer with the summary CRC — but a message costs one ``struct.pack`` and two bytearray appends
(about 1 µs instead of 6: the recorder writes five per simulated millisecond). Every record is handed to
the OS as soon as it is complete (a chunk with its indexes in one write), so a killed writer loses at most
the chunk in progress. test/unit/test_bag_writer.py compares the bytes with the ``mcap`` library's and
reads the files back with rosbags and our reader (CRCs checked).
"""

from __future__ import annotations

import os
import struct
import zlib
from array import array
from collections.abc import Iterable, Mapping
from pathlib import Path

__all__ = ["McapFile"]

MAGIC = b"\x89MCAP0\r\n"
# opcodes (MCAP specification, "Records")
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX = 1, 2, 3, 4, 5, 6, 7
OP_CHUNK_INDEX, OP_ATTACHMENT_INDEX, OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX = 8, 0x0A, 0x0B, 0x0C, 0x0D
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F

_REC = struct.Struct("<BQ")  # opcode, body length
_MSG = struct.Struct("<BQHIQQ")  # record header + channel id, sequence, log time, publish time
_MSG_FIXED = 2 + 4 + 8 + 8


def _str(s: str) -> bytes:
    b = s.encode()
    return struct.pack("<I", len(b)) + b


def _map(m: Mapping[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in m.items())
    return struct.pack("<I", len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return _REC.pack(op, len(body)) + body


class McapFile:
    """Write one chunked MCAP file.

    Parameters
    ----------
    path
        File to create (must not exist).
    chunk_size
        A chunk is closed and written once its records exceed this many bytes.
    compression
        ``""``, ``"zstd"`` or ``"lz4"`` (MCAP chunk compression names).
    """

    def __init__(self, path: str | os.PathLike[str], *, chunk_size: int = 1 << 20, compression: str = "",
                 profile: str = "", library: str = "") -> None:
        if compression == "zstd":
            import zstandard

            self._compress = zstandard.ZstdCompressor().compress
        elif compression == "lz4":
            import lz4.frame

            self._compress = lz4.frame.compress
        elif compression:
            raise ValueError(f"unknown MCAP compression {compression!r}")
        self._compression = compression
        self._fd = os.open(Path(path), os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0
        self._chunk_size = int(chunk_size)
        self._schemas: list[bytes] = []  # record bytes, summary copies
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}
        self._t_start = 0
        self._t_end = 0
        self._n_chunks = 0
        self._n_metadata = 0
        self._reset_chunk()
        self._write(MAGIC + _record(OP_HEADER, _str(profile) + _str(library)))

    # --- output --------------------------------------------------------------------------------
    def _write(self, data: bytes | bytearray) -> None:
        view = memoryview(data)
        n = 0
        while n < len(view):
            n += os.write(self._fd, view[n:])
        self._pos += n

    def _reset_chunk(self) -> None:
        self._buf = bytearray()
        self._index: dict[int, array] = {}
        self._c_start = -1
        self._c_end = 0

    # --- records -------------------------------------------------------------------------------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        rec = _record(OP_SCHEMA, struct.pack("<H", sid) + _str(name) + _str(encoding)
                      + struct.pack("<I", len(data)) + bytes(data))
        self._schemas.append(rec)
        self._buf += rec
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Mapping[str, str] | None = None) -> int:
        cid = len(self._channels) + 1
        rec = _record(OP_CHANNEL, struct.pack("<HH", cid, schema_id) + _str(topic) + _str(message_encoding)
                      + _map(metadata or {}))
        self._channels.append(rec)
        self._counts[cid] = 0
        self._buf += rec
        return cid

    def add_message(self, channel_id: int, log_time: int, publish_time: int, data: bytes | bytearray) -> None:
        """Append one message (``channel_id`` from :meth:`register_channel`; times [ns])."""
        buf = self._buf
        idx = self._index.get(channel_id)
        if idx is None:
            idx = self._index[channel_id] = array("Q")
        idx.append(log_time)
        idx.append(len(buf))
        buf += _MSG.pack(OP_MESSAGE, _MSG_FIXED + len(data), channel_id, 0, log_time, publish_time)
        buf += data
        self._counts[channel_id] += 1
        if self._c_start < 0 or log_time < self._c_start:
            self._c_start = log_time
        if log_time > self._c_end:
            self._c_end = log_time
        if len(buf) > self._chunk_size:
            self.flush()

    def add_messages(self, messages: Iterable[tuple[int, int, bytes | bytearray]]) -> None:
        """Append ``(channel_id, log_time, data)`` messages (publish time = log time), in order."""
        add = self.add_message
        for cid, t, data in messages:
            add(cid, t, t, data)

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """A metadata record, written at once (outside the chunk in progress, as the mcap library does)."""
        rec = _record(OP_METADATA, _str(name) + _map(values))
        self._metadata_indexes.append(_record(OP_METADATA_INDEX, struct.pack("<QQ", self._pos, len(rec))
                                              + _str(name)))
        self._n_metadata += 1
        self._write(rec)

    def flush(self) -> None:
        """Write the chunk in progress (if it holds a message) with its message indexes."""
        if not self._index:
            return
        records = bytes(self._buf)
        body = self._compress(records) if self._compression else records
        chunk = _record(OP_CHUNK, struct.pack("<QQQI", self._c_start, self._c_end, len(records),
                                              zlib.crc32(records))
                        + _str(self._compression) + struct.pack("<Q", len(body)) + body)
        start = self._pos
        offsets, parts, at = [], [], start + len(chunk)
        for cid, idx in self._index.items():
            rec = _record(OP_MESSAGE_INDEX, struct.pack("<HI", cid, 8 * len(idx)) + idx.tobytes())
            offsets.append(struct.pack("<HQ", cid, at))
            parts.append(rec)
            at += len(rec)
        indexes = b"".join(parts)
        self._chunk_indexes.append(_record(
            OP_CHUNK_INDEX,
            struct.pack("<QQQQ", self._c_start, self._c_end, start, len(chunk))
            + struct.pack("<I", 10 * len(offsets)) + b"".join(offsets)
            + struct.pack("<Q", len(indexes)) + _str(self._compression)
            + struct.pack("<QQ", len(body), len(records))))
        self._write(chunk + indexes)
        self._t_start = self._c_start if self._n_chunks == 0 else min(self._t_start, self._c_start)
        self._t_end = max(self._t_end, self._c_end)
        self._n_chunks += 1
        self._reset_chunk()

    def finish(self) -> None:
        """Last chunk, data end, summary and footer; closes the file."""
        self.flush()
        # schemas or channels registered after the last message: a records-only chunk is not written
        # (nor by the mcap library); the summary below still lists them
        self._write(_record(OP_DATA_END, struct.pack("<I", 0)))
        summary_start = self._pos
        groups: list[tuple[int, bytes]] = [
            (OP_SCHEMA, b"".join(self._schemas)),
            (OP_CHANNEL, b"".join(self._channels)),
            (OP_STATISTICS, _record(OP_STATISTICS, struct.pack(
                "<QHIIIIQQ", sum(self._counts.values()), len(self._schemas), len(self._channels), 0,
                self._n_metadata, self._n_chunks, self._t_start, self._t_end)
                + struct.pack("<I", 10 * sum(1 for n in self._counts.values() if n))
                + b"".join(struct.pack("<HQ", c, n) for c, n in self._counts.items() if n))),
            (OP_CHUNK_INDEX, b"".join(self._chunk_indexes)),
            (OP_ATTACHMENT_INDEX, b""),
            (OP_METADATA_INDEX, b"".join(self._metadata_indexes)),
        ]
        summary = bytearray()
        offsets = bytearray()
        for op, data in groups:
            offsets += _record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, summary_start + len(summary),
                                                              len(data)))
            summary += data
        offset_start = summary_start + len(summary)
        summary += offsets
        crc = zlib.crc32(summary)
        footer_head = _REC.pack(OP_FOOTER, 20) + struct.pack("<QQ", summary_start, offset_start)
        crc = zlib.crc32(footer_head, crc)
        self._write(bytes(summary) + footer_head + struct.pack("<I", crc) + MAGIC)
        self.close()

    @property
    def message_counts(self) -> dict[int, int]:
        """Messages added per channel id (written or in the chunk in progress)."""
        return dict(self._counts)

    def time_range(self) -> tuple[int, int] | None:
        """(first, last) log time [ns] of the messages added so far, or None."""
        lo, hi = (self._t_start, self._t_end) if self._n_chunks else (-1, 0)
        if self._c_start >= 0:
            lo = self._c_start if lo < 0 else min(lo, self._c_start)
            hi = max(hi, self._c_end)
        return None if lo < 0 else (lo, hi)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    @property
    def closed(self) -> bool:
        return self._fd < 0
