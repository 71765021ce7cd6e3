"""BagWriter: rosbag2-conformant MCAP (profile ros2, ros2msg schemas, cdr, QoS metadata, metadata.yaml v9).

Follows ``rosbag2_storage_mcap/src/mcap_storage.cpp`` (jazzy): full
concatenated schemas, channel metadata ``offered_qos_profiles`` + ``topic_type_hash``, a ``rosbag2``
metadata record, a Statistics record, uncompressed chunks; the MCAP records themselves are written by
:class:`compactor_ros.bag.mcap_file.McapFile`. Every record goes straight to the OS when it is
complete, so a writer killed with SIGKILL loses at most the chunk in progress. No rclpy: the caller hands
in CDR bytes (raw subscriptions, or ``rclpy.serialization.serialize_message`` in cli code).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from compactor_ros.bag.mcap_file import McapFile
from compactor_ros.bag.schema import SENSOR_QOS, full_definition, qos_metadata_yaml, qos_v9, type_hash
from compactor_ros.errors import BagError

__all__ = ["BagWriter"]

_COMPRESSION = {"none": "", "zstd": "zstd", "lz4": "lz4"}  # option → MCAP chunk compression name


class _Topic:
    __slots__ = ("channel_id", "msgtype", "name", "qos", "type_hash")

    def __init__(self, name: str, msgtype: str, qos: dict[str, Any], channel_id: int, thash: str) -> None:
        self.name, self.msgtype, self.qos = name, msgtype, qos
        self.channel_id, self.type_hash = channel_id, thash


class BagWriter:
    """Write one rosbag2 bag: a directory with ``<name>_0.mcap`` and ``metadata.yaml``, or a bare ``.mcap``.

    Parameters
    ----------
    path
        Bag directory (created; must not exist) or a file path ending in ``.mcap`` (no metadata.yaml).
    chunk_size
        Uncompressed chunk size [bytes]; a chunk is written to disk as soon as it is full.
    compression
        ``"none"`` (what rosbag2 writes), ``"zstd"`` or ``"lz4"`` chunk compression.
    ros_distro
        Value of ``ros_distro`` in the metadata.

    Use as a context manager, or call :meth:`close`. Times are nanoseconds (sim time in sim runs).
    """

    def __init__(self, path: str | os.PathLike[str], *, chunk_size: int = 1 << 20,
                 compression: str = "none", ros_distro: str = "jazzy") -> None:
        if compression not in _COMPRESSION:
            raise BagError(f"compression '{compression}' is not one of {', '.join(_COMPRESSION)}")
        if chunk_size < 1024:
            raise BagError(f"chunk_size {chunk_size} bytes is too small (>= 1024)")
        p = Path(path)
        if p.exists():
            raise BagError(f"bag already exists, refusing to overwrite: {p}")
        if p.suffix == ".mcap":
            self.directory: Path | None = None
            self.mcap_path = p
            parent = p.parent
        else:
            self.directory = p
            self.mcap_path = p / f"{p.name}_0.mcap"
            parent = p
        try:
            parent.mkdir(parents=True, exist_ok=self.directory is None)
            self._file = McapFile(self.mcap_path, chunk_size=chunk_size,
                                  compression=_COMPRESSION[compression],
                                  profile="ros2", library="compactor_ros")
        except FileExistsError:
            raise BagError(f"bag already exists, refusing to overwrite: {p}") from None
        except OSError as exc:
            raise BagError(f"cannot create bag {p}: {exc.strerror}") from None
        self.path = p
        self.ros_distro = ros_distro
        self._compression = compression
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._closed = False

    # --- topics --------------------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, qos: dict[str, Any] | None = None) -> int:
        """Register a topic (idempotent for the same type); returns its MCAP channel id."""
        if self._closed:
            raise BagError(f"bag {self.path} is closed")
        if name in self._topics:
            t = self._topics[name]
            if t.msgtype != msgtype:
                raise BagError(f"topic {name}: registered as {t.msgtype}, not {msgtype}")
            return t.channel_id
        qos = dict(qos if qos is not None else SENSOR_QOS)
        if msgtype not in self._schemas:
            text = full_definition(msgtype)
            self._schemas[msgtype] = self._file.register_schema(msgtype, "ros2msg", text.encode())
        thash = type_hash(msgtype)
        cid = self._file.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[msgtype],
            metadata={"offered_qos_profiles": qos_metadata_yaml(qos), "topic_type_hash": thash},
        )
        self._topics[name] = _Topic(name, msgtype, qos, cid, thash)
        return cid

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic."""
        per_channel = self._file.message_counts
        return {n: per_channel[t.channel_id] for n, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(self._file.message_counts.values())

    # --- messages ------------------------------------------------------------------------------
    def write(self, name: str, data: bytes, log_time: int, publish_time: int | None = None) -> None:
        """Append one CDR-serialised message.

        Parameters
        ----------
        name
            A topic registered with :meth:`add_topic`.
        data
            CDR bytes (with the 4-byte encapsulation header).
        log_time
            Receive time [ns]; in sim runs the sim time of the message (its ``header.stamp``).
        publish_time
            Send time [ns]; defaults to ``log_time``.
        """
        t = self._topics.get(name)
        if t is None:
            raise BagError(f"topic {name} was not registered with add_topic()")
        if self._closed:
            raise BagError(f"bag {self.path} is closed")
        log_time = int(log_time)
        self._file.add_message(t.channel_id, log_time,
                               int(publish_time) if publish_time is not None else log_time, data)

    def write_many(self, messages: Iterable[tuple[int, int, bytes]]) -> None:
        """Append ``(channel id, log_time [ns], CDR bytes)`` messages in order (publish time = log time).

        The channel id is what :meth:`add_topic` returned; the bulk path of a recorder that receives many
        messages at once (one call instead of one :meth:`write` per message).
        """
        if self._closed:
            raise BagError(f"bag {self.path} is closed")
        self._file.add_messages(messages)

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS (survives a later SIGKILL)."""
        if not self._closed:
            self._file.flush()

    # --- metadata ------------------------------------------------------------------------------
    def metadata(self, custom_data: dict[str, str] | None = None) -> dict[str, Any]:
        """The rosbag2 BagMetadata (version 9) of what has been written so far."""
        span = self._file.time_range()
        start, duration = (span[0], span[1] - span[0]) if span is not None else (0, 0)
        counts = self.counts
        count = sum(counts.values())
        name = self.mcap_path.name
        return {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": [qos_v9(t.qos)],
                        "type_description_hash": t.type_hash,
                    },
                    "message_count": counts[t.name],
                }
                for t in self._topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [name],
            "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": dict(custom_data) if custom_data else None,
            "ros_distro": self.ros_distro,
        }

    def close(self, custom_data: dict[str, str] | None = None) -> None:
        """Finish the MCAP file (summary, Statistics, ``rosbag2`` metadata record) and write metadata.yaml.

        Parameters
        ----------
        custom_data
            Optional string key/values stored as ``custom_data`` (e.g. the resolved config, the seed).
        """
        if self._closed:
            return
        self._closed = True
        meta = self.metadata(custom_data)
        try:
            self._file.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
                meta, sort_keys=False, default_flow_style=False)})
            self._file.finish()
        finally:
            self._file.close()
        if self.directory is not None:
            tmp = self.directory / "metadata.yaml.tmp"
            tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": meta}, sort_keys=False,
                                          default_flow_style=False))
            tmp.replace(self.directory / "metadata.yaml")

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
