"""``write_sim_bag``: an in-process SimResult as the same topics, types and stamps as the node graph records.

Used by ``compactor sim --bag DIR`` so in-process and distributed runs compare 1:1 with the same tools. The
messages are encoded by a small pure-Python CDR (XCDR1, little endian) writer for the few fixed types of a
run, so ``bag/`` stays free of rclpy; tests decode them with rosbags (an independent implementation).
Conventions are those of ``nodes/plant_node.py`` and ``nodes/_convert.py`` (REP-145: z'' + g on
``linear_acceleration.z``; frames ``seat`` / ``cab_floor``; covariance[0] = -1 for orientation and angular
velocity; stamps t_k = k·dt_ns of the recorded interval).
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import yaml

from compactor_ros.bag.schema import TOPICS
from compactor_ros.bag.writer import BagWriter
from compactor_ros.errors import BagError

__all__ = ["cdr_clock", "cdr_diagnostic_array", "cdr_imu", "cdr_joint_state", "write_sim_bag"]

_ENCAP = b"\x00\x01\x00\x00"  # CDR_LE, options 0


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


def _arr(result: Any, name: str, n: int | None = None) -> np.ndarray:
    a = getattr(result, name, None)
    if a is None:
        raise BagError(f"write_sim_bag: the result has no '{name}' array")
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 1 or (n is not None and len(a) != n):
        raise BagError(f"write_sim_bag: '{name}' must be 1-D with {n} samples, got shape {a.shape}")
    return a


def write_sim_bag(path: str | os.PathLike[str], result: Any, *, chunk_size: int = 1 << 20,
                  command_shift: int = 0) -> dict[str, int]:
    """Write ``result`` (a ``sim.SimResult``) as a rosbag2 MCAP bag with the graph's topics and stamps.

    Parameters
    ----------
    path
        Bag directory to create (must not exist), or a ``.mcap`` file.
    result
        Arrays ``t`` [s], ``seat_acc``, ``floor_acc`` [m/s², gravity excluded], ``e`` [m], ``ec`` [m/s],
        ``seat_vel`` [m/s], ``force`` [N], ``u`` [N] of the recorded interval, and ``.config``.
    chunk_size
        MCAP chunk size [bytes].
    command_shift
        Index shift between the ``u`` array and the command answering sample k: the command stamped t_k is
        ``u[k + command_shift]`` (0 when ``u[k]`` is the command computed from sample k).

    Returns
    -------
    dict
        Messages written per topic.
    """
    cfg = result.config
    t = _arr(result, "t")
    n = len(t)
    if n == 0:
        raise BagError("write_sim_bag: the result has no samples")
    arrays = {k: _arr(result, k, n) for k in ("seat_acc", "floor_acc", "e", "ec", "seat_vel", "force", "u")}
    z_s = getattr(result, "z_s", None)
    z_s = np.asarray(z_s, float) if z_s is not None else np.full(n, math.nan)
    g = float(cfg.gravity)
    dt_ns = round(float(cfg.run.dt_exchange) * 1e9)
    k = np.rint(t * 1e9 / dt_ns).astype(np.int64)
    stamps = k * dt_ns
    if np.any(np.diff(stamps) != dt_ns):
        raise BagError("write_sim_bag: sample times are not on the exchange grid k*dt")
    controlled = str(cfg.run.seat) in ("sac", "sac+nss")
    T = TOPICS
    with BagWriter(path, chunk_size=chunk_size) as w:
        for key in ("clock", "seat_imu", "floor_imu", "suspension", "command", "status"):
            if key == "command" and not controlled:
                continue
            w.add_topic(T[key].name, T[key].msgtype, T[key].qos)
        seat, floor = arrays["seat_acc"], arrays["floor_acc"]
        e, ec, sv, force, u = (arrays[x] for x in ("e", "ec", "seat_vel", "force", "u"))
        names = ["seat_suspension", "seat_heave"]
        for i in range(n):
            s = int(stamps[i])
            w.write(T["clock"].name, cdr_clock(s), s)
            w.write(T["floor_imu"].name, cdr_imu(s, "cab_floor", float(floor[i]) + g), s)
            w.write(T["seat_imu"].name, cdr_imu(s, "seat", float(seat[i]) + g), s)
            w.write(T["suspension"].name, cdr_joint_state(
                s, names, (e[i], z_s[i]), (ec[i], sv[i]), (force[i], 0.0)), s)
            j = i + command_shift
            if controlled and 0 <= j < n:
                w.write(T["command"].name, cdr_joint_state(s, ["seat_actuator"], (), (), (u[j],)), s)
        s_end = int(stamps[-1])
        w.write(T["status"].name, cdr_diagnostic_array(s_end, "plant", {
            "state": "finished", "source": "compactor sim (in-process)", "model": str(cfg.run.model),
            "seat": str(cfg.run.seat), "seed": int(cfg.run.seed), "config_digest": cfg.digest(),
        }, message="finished"), s_end)
        counts = w.counts
        w.close({
            "compactor_config": yaml.safe_dump(cfg.to_dict(), sort_keys=True),
            "compactor_config_digest": cfg.digest(),
            "compactor_source": "sim",
        })
    return counts
