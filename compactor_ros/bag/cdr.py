"""CDR (XCDR1) encoders and decoders for the few message types of a run, in pure Python (no rclpy).

Layout rules: a 4-byte encapsulation header (byte 1: 1 = little endian, 0 = big endian), then the
fields, each aligned to its own size relative to the end of the encapsulation header; strings are a
uint32 length (NUL included) and the bytes. The encoders write little endian (what rclpy writes on
x86/ARM); the decoders read both. One implementation serves the bag reader, the bag writer of
``compactor sim --bag`` and the nodes' raw subscriptions; test_bag_cdr.py compares each with rosbags'
(independent) serializer and deserializer.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "ImuHead",
    "cdr_clock",
    "cdr_diagnostic_array",
    "cdr_imu",
    "cdr_joint_state",
    "diagnostic_value_text",
    "imu_accel_from_cdr",
    "imu_from_cdr",
    "imu_z_from_cdr",
    "joint_state_from_cdr",
    "stamp_from_cdr",
]

_ENCAP = b"\x00\x01\x00\x00"  # CDR_LE, options 0


# --- encoders ------------------------------------------------------------------------------------------
class _Cdr:
    """Append-only XCDR1 little-endian encoder; alignment is relative to the end of the encapsulation."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray(_ENCAP)

    def _align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        if pad:
            self.buf += b"\x00" * pad

    def u8(self, v: int) -> None:
        self.buf += struct.pack("<B", v)

    def i32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<i", v)

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", v)

    def f64s(self, values: Sequence[float]) -> None:
        self._align(8)
        self.buf += struct.pack(f"<{len(values)}d", *values)

    def string(self, s: str) -> None:
        b = s.encode()
        self.u32(len(b) + 1)
        self.buf += b + b"\x00"

    def f64_seq(self, values: Sequence[float]) -> None:
        self.u32(len(values))
        if len(values):
            self.f64s(values)

    def str_seq(self, values: Sequence[str]) -> None:
        self.u32(len(values))
        for s in values:
            self.string(s)

    def time(self, t_ns: int) -> None:
        sec, nsec = divmod(int(t_ns), 1_000_000_000)
        self.i32(sec)
        self.u32(nsec)

    def header(self, t_ns: int, frame_id: str) -> None:
        self.time(t_ns)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return bytes(self.buf)


_NOT_PROVIDED = (-1.0,) + (0.0,) * 8  # REP-145: covariance[0] = -1, "this field is not provided"


def cdr_clock(t_ns: int) -> bytes:
    """rosgraph_msgs/msg/Clock."""
    w = _Cdr()
    w.time(t_ns)
    return w.bytes()


def cdr_imu(t_ns: int, frame_id: str, acc_z: float, acc_covariance: Sequence[float] | None = None) -> bytes:
    """sensor_msgs/msg/Imu with only linear_acceleration.z [m/s², gravity included] provided."""
    w = _Cdr()
    w.header(t_ns, frame_id)
    w.f64s((0.0, 0.0, 0.0, 1.0))  # orientation (identity; not provided)
    w.f64s(_NOT_PROVIDED)
    w.f64s((0.0, 0.0, 0.0))  # angular_velocity
    w.f64s(_NOT_PROVIDED)
    w.f64s((0.0, 0.0, float(acc_z)))
    w.f64s(tuple(acc_covariance) if acc_covariance is not None else (0.0,) * 9)  # zeros = unknown
    return w.bytes()


def cdr_joint_state(t_ns: int, names: Sequence[str], position: Sequence[float], velocity: Sequence[float],
                    effort: Sequence[float]) -> bytes:
    """sensor_msgs/msg/JointState."""
    w = _Cdr()
    w.header(t_ns, "")
    w.str_seq(names)
    w.f64_seq([float(x) for x in position])
    w.f64_seq([float(x) for x in velocity])
    w.f64_seq([float(x) for x in effort])
    return w.bytes()


def diagnostic_value_text(v: Any) -> str:
    """KeyValue text of a diagnostic value: floats in repr (round-trip), containers as JSON."""
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (dict, list, tuple)):
        return json.dumps(v, default=str)
    return "" if v is None else str(v)


def cdr_diagnostic_array(t_ns: int, name: str, values: Mapping[str, Any], message: str = "",
                         level: int = 0, hardware_id: str = "compactor_ros") -> bytes:
    """diagnostic_msgs/msg/DiagnosticArray, one status (the layout of nodes/_convert.diagnostic_array)."""
    w = _Cdr()
    w.header(t_ns, "")
    w.u32(1)
    w.u8(level)
    w.string(name)
    w.string(message)
    w.string(hardware_id)
    w.u32(len(values))
    for k, v in values.items():
        w.string(str(k))
        w.string(diagnostic_value_text(v))
    return w.bytes()


# --- decoders ------------------------------------------------------------------------------------------
# Deserialising an Imu into a Python object costs ~25 µs; the graph and the analysis need a few numbers
# of it. These parse the bytes directly.
_STAMP = {True: struct.Struct("<iI"), False: struct.Struct(">iI")}  # sec, nanosec
_HEAD = {True: struct.Struct("<iII"), False: struct.Struct(">iII")}  # sec, nanosec, frame_id length
_U32 = {True: struct.Struct("<I"), False: struct.Struct(">I")}
_XYZ = {True: struct.Struct("<3d"), False: struct.Struct(">3d")}
_Z = {True: struct.Struct("<d"), False: struct.Struct(">d")}
#: Doubles between the aligned end of the Header and linear_acceleration: orientation (4), its
#: covariance (9), angular_velocity (3), its covariance (9).
_IMU_LA = 8 * (4 + 9 + 3 + 9)
_IMU_TAIL = 8 * (3 + 9)  # linear_acceleration and its covariance


def _little(data: bytes) -> bool:
    """Byte order of the encapsulation header (CDR_LE / CDR_BE; ValueError for anything else)."""
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError("not a plain CDR payload (encapsulation header)")
    return data[1] == 1


def stamp_from_cdr(data: bytes) -> int:
    """Stamp [ns] of a CDR message whose first field is a Header or a Time (Imu, JointState, Clock, ...)."""
    sec, nsec = _STAMP[data[1] == 1].unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


class ImuHead:
    """The fields of an Imu that analysis needs: stamp, frame_id, linear_acceleration."""

    __slots__ = ("frame_id", "nanosec", "sec", "x", "y", "z")

    def __init__(self, sec: int, nanosec: int, frame_id: str, x: float, y: float, z: float) -> None:
        self.sec, self.nanosec, self.frame_id = sec, nanosec, frame_id
        self.x, self.y, self.z = x, y, z


def _imu_layout(data: bytes) -> tuple[bool, int, int, int, int]:
    """(little endian, sec, nanosec, frame_id length incl. NUL, offset of linear_acceleration)."""
    if len(data) < 16 or data[0] != 0 or data[1] > 1:
        raise ValueError("not a plain CDR sensor_msgs/Imu (encapsulation header or length)")
    le = data[1] == 1
    sec, nsec, slen = _HEAD[le].unpack_from(data, 4)
    off = 16 + slen
    off += (-(off - 4)) % 8
    la = off + _IMU_LA
    if slen < 1 or len(data) < la + _IMU_TAIL:
        raise ValueError("CDR Imu shorter than its fields")
    return le, sec, nsec, slen, la


def imu_accel_from_cdr(data: bytes) -> tuple[int, int, float, float, float] | None:
    """(sec, nanosec, x, y, z) of a CDR ``sensor_msgs/msg/Imu`` (linear_acceleration); None if not plain
    CDR. The bag reader's fast path (no frame_id, no object per message)."""
    try:
        le, sec, nsec, _slen, la = _imu_layout(data)
    except (ValueError, struct.error):
        return None
    return (sec, nsec, *_XYZ[le].unpack_from(data, la))


def imu_from_cdr(data: bytes) -> ImuHead | None:
    """Stamp, frame_id and linear_acceleration of a CDR ``sensor_msgs/msg/Imu``; None if not plain CDR."""
    try:
        le, sec, nsec, slen, la = _imu_layout(data)
    except (ValueError, struct.error):
        return None
    x, y, z = _XYZ[le].unpack_from(data, la)
    return ImuHead(sec, nsec, data[16:16 + slen - 1].decode("utf-8", "replace"), x, y, z)


def imu_z_from_cdr(data: bytes) -> tuple[int, float]:
    """(stamp [ns], linear_acceleration.z [m/s²]) of a serialized sensor_msgs/Imu; ValueError if malformed."""
    le, sec, nsec, _slen, la = _imu_layout(data)
    return sec * 1_000_000_000 + nsec, _Z[le].unpack_from(data, la + 16)[0]


def _align(off: int, n: int) -> int:
    return off + ((-(off - 4)) % n)


def _f64_seq(data: bytes, off: int, le: bool) -> tuple[tuple[float, ...], int]:
    off = _align(off, 4)
    (n,) = _U32[le].unpack_from(data, off)
    off += 4
    if n == 0:
        return (), off
    off = _align(off, 8)
    vals = struct.unpack_from(f"{'<' if le else '>'}{n}d", data, off)
    return vals, off + 8 * n


def joint_state_from_cdr(data: bytes) -> tuple[int, list[str], tuple[float, ...], tuple[float, ...],
                                                tuple[float, ...]]:
    """(stamp [ns], name, position, velocity, effort) of a serialized sensor_msgs/JointState."""
    le = _little(data)
    sec, nsec, slen = _HEAD[le].unpack_from(data, 4)
    off = _align(16 + slen, 4)
    u32 = _U32[le]
    (n,) = u32.unpack_from(data, off)
    off += 4
    names = []
    for _ in range(n):
        off = _align(off, 4)
        (ln,) = u32.unpack_from(data, off)
        names.append(data[off + 4:off + 3 + ln].decode())
        off += 4 + ln
    pos, off = _f64_seq(data, off, le)
    vel, off = _f64_seq(data, off, le)
    eff, off = _f64_seq(data, off, le)
    return sec * 1_000_000_000 + nsec, names, pos, vel, eff
