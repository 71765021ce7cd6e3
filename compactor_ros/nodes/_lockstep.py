"""Per-step hot path of the lock-step graph: pre-serialised step messages and the batched consumer feed.

Every delivered DDS sample costs the reader ~50 µs and the writer ~25 µs of CPU in rclpy (measured with
``benchmarks/bench_graph.py``); the numerics of a step cost ~40 µs. Two things therefore keep the graph near
a bare two-process ping-pong (docs/graph.md, "Throughput"):

* :class:`ImuCdr`, :class:`JointStateCdr`, :class:`ClockCdr` — the plant's and the controller's per-step
  messages as byte templates: only the stamp and the values are packed into a pre-built buffer
  (``struct.pack_into``), byte-identical to ``bag.cdr.cdr_imu`` / ``cdr_joint_state`` / ``cdr_clock``.
  On the critical path the same templates are one ``struct.Struct`` each (constant chunks and fields,
  :func:`_frame`): :class:`StepRecord` builds all four step messages of an exchange with their batch
  record headers in one ``pack``, :class:`CommandCdr` the command, and :class:`SuspensionReader` /
  :class:`CommandReader` read a message by one ``unpack_from`` (fewer Python calls per step: in the graph
  each costs several times what it costs in a tight loop, its caches being cold after the DDS hand-off).
* :class:`StepBatch` / :func:`unpack_steps` — the batched feed ``topics.steps``: every ``step_batch`` steps
  the plant publishes one raw ``std_msgs/msg/UInt8MultiArray`` carrying the exact serialized bytes of that
  span's /clock, /seat/suspension, /cab_floor/imu, /seat/imu and of the /seat/command replies it received.
  Consumers that only record or evaluate (recorder, metrics in lock-step) take the step messages from it:
  one delivery per batch instead of one per message, the same bytes and stamps as on the per-step topics
  (which stay published for anyone else), so the bag and the comfort numbers do not change.

Batch payload (inside the UInt8MultiArray's ``data``): records ``[u8 key index][u32 length][bytes]``, in the
order the plant sent or received them; key index = position in :data:`STEP_KEYS`.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator, Sequence
from typing import Any

__all__ = [
    "BATCH_LISTENERS",
    "BATCH_MSGTYPE",
    "STEP_KEYS",
    "ClockCdr",
    "CommandCdr",
    "CommandReader",
    "ImuCdr",
    "JointStateCdr",
    "PlantFeed",
    "StepBatch",
    "StepRecord",
    "SuspensionReader",
    "subscribe_step_batches",
    "subscribe_steps",
    "unpack_steps",
]

#: Logical topic keys (bag/schema.py) a batch may carry, by record index.
STEP_KEYS = ("clock", "suspension", "floor_imu", "seat_imu", "command")
BATCH_MSGTYPE = "std_msgs/msg/UInt8MultiArray"
#: Plant topics a consumer on the batched feed subscribes (the plant waits for these matches at start).
BATCH_LISTENERS = ("steps", "status")

_ENCAP = b"\x00\x01\x00\x00"  # CDR little endian
_STAMP = struct.Struct("<iI")
_REC = struct.Struct("<BI")
_U32 = struct.Struct("<I")
_F64 = struct.Struct("<d")
_F64X2 = struct.Struct("<2d")
# UInt8MultiArray: layout.dim (empty sequence), layout.data_offset, data (sequence<uint8>)
_BATCH_HEAD = struct.Struct("<III")
_BATCH_DATA = 4 + _BATCH_HEAD.size


def _align(off: int, n: int) -> int:
    return off + (-(off - 4)) % n


def _string(buf: bytearray, s: str) -> None:
    b = s.encode()
    buf += b"\x00" * ((-(len(buf) - 4)) % 4)
    buf += _U32.pack(len(b) + 1) + b + b"\x00"


def _frame(template: bytes | bytearray, fields: Sequence[tuple[int, str]]
           ) -> tuple[struct.Struct, tuple[bytes, ...]]:
    """A byte template with variable fields as one ``struct.Struct`` and its constant chunks.

    ``fields``: (offset, struct codes) in increasing offset order, e.g. ``(4, "iI")`` for a stamp.
    ``st.pack(c[0], *field_0, c[1], *field_1, ..., c[n])`` is the template with the fields packed in (one C
    call instead of a copy and a ``pack_into`` per field); ``st.unpack_from(data)`` gives the constant
    chunks and the fields of ``data`` in the same order (a reader compares the chunks with ``c``).
    """
    fmt, consts, pos = "<", [], 0
    for off, codes in fields:
        if off < pos:
            raise ValueError("fields overlap or are not in offset order")
        fmt += f"{off - pos}s{codes}"
        consts.append(bytes(template[pos:off]))
        pos = off + struct.calcsize("<" + codes)
    fmt += f"{len(template) - pos}s"
    consts.append(bytes(template[pos:]))
    return struct.Struct(fmt), tuple(consts)


class ClockCdr:
    """rosgraph_msgs/msg/Clock bytes for a stamp (== ``cdr_clock``)."""

    __slots__ = ("_buf",)

    def __init__(self) -> None:
        self._buf = bytearray(_ENCAP + bytes(8))

    def pack(self, t_ns: int) -> bytes:
        _STAMP.pack_into(self._buf, 4, *divmod(t_ns, 1_000_000_000))
        return bytes(self._buf)


class ImuCdr:
    """sensor_msgs/msg/Imu bytes of one frame with only linear_acceleration.z set (== ``cdr_imu``)."""

    __slots__ = ("_buf", "_z")

    def __init__(self, frame_id: str, acc_covariance: Sequence[float] | None = None) -> None:
        from compactor_ros.bag.cdr import cdr_imu

        tmpl = bytearray(cdr_imu(0, frame_id, 0.0, acc_covariance))
        n = _U32.unpack_from(tmpl, 12)[0]
        # orientation 4, its covariance 9, angular_velocity 3, its covariance 9, linear_acceleration x, y
        self._z = _align(16 + n, 8) + 8 * 27
        self._buf = tmpl

    def pack(self, t_ns: int, acc_z: float) -> bytes:
        buf = self._buf
        _STAMP.pack_into(buf, 4, *divmod(t_ns, 1_000_000_000))
        _F64.pack_into(buf, self._z, acc_z)
        return bytes(buf)


class JointStateCdr:
    """sensor_msgs/msg/JointState bytes for fixed joint names and sequence lengths (== ``cdr_joint_state``
    with an empty frame_id)."""

    __slots__ = ("_buf", "_fmt", "_off")

    def __init__(self, names: Sequence[str], n_position: int, n_velocity: int, n_effort: int) -> None:
        buf = bytearray(_ENCAP + bytes(8))
        _string(buf, "")
        buf += b"\x00" * ((-(len(buf) - 4)) % 4)
        buf += _U32.pack(len(names))
        for s in names:
            _string(buf, s)
        offs, counts = [], (n_position, n_velocity, n_effort)
        for n in counts:
            buf += b"\x00" * ((-(len(buf) - 4)) % 4)
            buf += _U32.pack(n)
            if n:
                buf += b"\x00" * ((-(len(buf) - 4)) % 8)
            offs.append(len(buf))
            buf += bytes(8 * n)
        self._buf = buf
        self._off = [(o, struct.Struct(f"<{n}d")) for o, n in zip(offs, counts, strict=True) if n]
        self._fmt = counts

    def pack(self, t_ns: int, *values: Sequence[float]) -> bytes:
        """``pack(t_ns, *sequences)``: the non-empty ones of (position, velocity, effort), in that order,
        with the lengths given at construction."""
        buf = self._buf
        _STAMP.pack_into(buf, 4, *divmod(t_ns, 1_000_000_000))
        for (off, st), vals in zip(self._off, values, strict=True):
            st.pack_into(buf, off, *vals)
        return bytes(buf)


class CommandCdr:
    """The controller's /seat/command bytes (JointState ``joints``, effort [u]) for a stamp and u [N] in one
    ``struct.pack`` (== ``JointStateCdr(joints, 0, 0, 1).pack(t_ns, (u,))``)."""

    __slots__ = ("_c0", "_c1", "_c2", "_st")

    def __init__(self, joints: Sequence[str]) -> None:
        t = JointStateCdr(joints, 0, 0, 1)
        ((eff, _),) = t._off
        self._st, (self._c0, self._c1, self._c2) = _frame(t._buf, [(4, "iI"), (eff, "d")])

    def pack(self, t_ns: int, u: float) -> bytes:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        return self._st.pack(self._c0, sec, nsec, self._c1, u, self._c2)


class StepRecord:
    """The plant's four step messages of one exchange as batch records, built by one ``struct.pack``.

    ``pack(t_ns, e, z_s, ec, seat_vel, force, floor_z, seat_z)`` returns the records ``[clock][suspension]
    [floor_imu][seat_imu]`` (each a ``_REC`` header and the message bytes, == ``ClockCdr``,
    ``JointStateCdr(joints, 2, 2, 2)`` with position (e, z_s), velocity (ec, seat_vel), effort (force, 0),
    ``ImuCdr('cab_floor')`` and ``ImuCdr('seat')``); each message is ``rec[sl]`` for its slice in
    :attr:`slices` (clock, suspension, floor_imu, seat_imu).
    """

    __slots__ = ("_c", "_st", "slices")

    def __init__(self, joints: Sequence[str], acc_covariance: Sequence[float] | None = None) -> None:
        susp = JointStateCdr(joints, 2, 2, 2)
        floor, seat = ImuCdr("cab_floor", acc_covariance), ImuCdr("seat", acc_covariance)
        template = bytearray()
        fields: list[tuple[int, str]] = []
        slices = []
        for key, (buf, own) in enumerate(((ClockCdr()._buf, []),
                                          (susp._buf, [(o, f"{st.size // 8}d") for o, st in susp._off]),
                                          (floor._buf, [(floor._z, "d")]), (seat._buf, [(seat._z, "d")]))):
            template += _REC.pack(key, len(buf))
            base = len(template)
            template += buf
            fields += [(base + 4, "iI")] + [(base + o, c) for o, c in own]
            slices.append(slice(base, base + len(buf)))
        self._st, self._c = _frame(template, fields)
        self.slices = tuple(slices)

    def pack(self, t_ns: int, e: float, z_s: float, ec: float, seat_vel: float, force: float,
             floor_z: float, seat_z: float) -> bytes:
        s, ns = divmod(t_ns, 1_000_000_000)
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9 = self._c
        return self._st.pack(c0, s, ns, c1, s, ns, c2, e, z_s, c3, ec, seat_vel, c4, force, 0.0,
                             c5, s, ns, c6, floor_z, c7, s, ns, c8, seat_z, c9)


class SuspensionReader:
    """(stamp [ns], e, e', z_s') of the plant's /seat/suspension bytes by fixed offsets; None for any other
    layout (other joint names or order, other lengths, big endian: decode those in general)."""

    __slots__ = ("_c", "_len", "_st")

    def __init__(self, joints: Sequence[str]) -> None:
        t = JointStateCdr(joints, 2, 2, 2)
        (pos, _), (vel, _), _eff = t._off
        self._len = len(t._buf)
        # encapsulation | stamp | frame_id, names, position length | e, z_s | velocity length | e', z_s' |
        # the rest
        self._st, self._c = _frame(t._buf, [(4, "iI"), (pos, "2d"), (vel, "2d")])

    def read(self, data: bytes) -> tuple[int, float, float, float] | None:
        if len(data) != self._len:
            return None
        c0, sec, nsec, c1, e, _zs, c2, ec, vel, _rest = self._st.unpack_from(data)
        if c0 != self._c[0] or c1 != self._c[1] or c2 != self._c[2]:
            return None
        return sec * 1_000_000_000 + nsec, e, ec, vel


class CommandReader:
    """(stamp [ns], u [N]) of a controller's /seat/command bytes (JointState ['seat_actuator'], effort [u]) by
    fixed offsets; None for any other layout."""

    __slots__ = ("_c", "_len", "_st")

    def __init__(self, joints: Sequence[str]) -> None:
        t = JointStateCdr(joints, 0, 0, 1)
        ((eff, _),) = t._off
        self._len = len(t._buf)
        # encapsulation | stamp | frame_id, names, empty position/velocity, effort length | u
        self._st, self._c = _frame(t._buf, [(4, "iI"), (eff, "d")])

    def read(self, data: bytes) -> tuple[int, float] | None:
        if len(data) != self._len:
            return None
        c0, sec, nsec, c1, u, _rest = self._st.unpack_from(data)
        if c0 != self._c[0] or c1 != self._c[1]:
            return None
        return sec * 1_000_000_000 + nsec, u


class StepBatch:
    """The plant's side of the batched feed: collect step messages, publish them as one raw sample."""

    __slots__ = ("_parts", "every", "n", "pub", "steps")

    def __init__(self, pub: Any, every: int) -> None:
        self.pub, self.every = pub, int(every)
        self._parts: list[bytes] = []
        self.n = 0       # records in the pending batch
        self.steps = 0   # steps since the last flush

    def add(self, key: int, data: bytes) -> None:
        """Queue the serialized message ``data`` of ``STEP_KEYS[key]``."""
        self._parts.append(_REC.pack(key, len(data)))
        self._parts.append(data)
        self.n += 1

    def extend(self, records: Sequence[bytes], n: int) -> None:
        """Queue ``n`` records given as alternating record headers (``_REC``) and serialized messages."""
        self._parts.extend(records)
        self.n += n

    def step(self) -> None:
        """One exchange done: publish when ``every`` steps are pending."""
        self.steps += 1
        if self.steps >= self.every:
            self.flush()

    def flush(self) -> None:
        """Publish what is pending (nothing if empty)."""
        if not self.n:
            return
        data = b"".join(self._parts)
        self.pub.publish(_ENCAP + _BATCH_HEAD.pack(0, 0, len(data)) + data)
        self._parts.clear()
        self.n = self.steps = 0


def unpack_steps(msg: bytes) -> Iterator[tuple[int, bytes]]:
    """(key index, serialized message) of every record of a raw batch sample, in order."""
    mv = memoryview(msg)
    if len(mv) < _BATCH_DATA or mv[1] != 1:
        raise ValueError("not a little-endian CDR step batch")
    _ndim, _off, size = _BATCH_HEAD.unpack_from(mv, 4)
    if _ndim:
        raise ValueError("step batch with a layout (not written by the plant)")
    off, end = _BATCH_DATA, _BATCH_DATA + size
    while off < end:
        key, n = _REC.unpack_from(mv, off)
        off += _REC.size
        yield key, bytes(mv[off:off + n])
        off += n


def _batch_qos() -> Any:
    from compactor_ros.bag import schema
    from compactor_ros.nodes import _qos

    return _qos.profile(schema.SENSOR_QOS)  # reliable, volatile: as the step topics it carries


class PlantFeed:
    """The plant's per-step publishing: byte templates for its four step topics, plus the batched feed.

    ``publish(t_ns, m, clock)`` sends /clock (if ``clock``), /seat/suspension, /cab_floor/imu and
    /seat/imu of exchange ``t_ns`` (in that order: the controller's input first) and queues the same bytes
    for the batch; ``command(data)`` queues a received /seat/command; ``step()`` ends an exchange (a batch
    goes out every ``every`` steps); ``flush()`` sends the rest (before the plant blocks or stops).

    A step topic without a matched reader is not published (an unmatched publish still costs ≈ 6 µs of
    the plant's critical path; in the default graph /clock and both IMUs have none, their consumers take
    the batch). Which topics have readers is looked up every :attr:`refresh_every` steps and at
    :meth:`refresh`: a reader that subscribes mid-run receives the topic from the next look-up on (as if it
    had matched that much later; the batch, and so the bag, carries every step regardless).
    """

    #: steps between two look-ups of the step topics' reader counts (0.05 s at 1 kHz)
    refresh_every = 50

    def __init__(self, node: Any, pubs: dict[str, Any], g: float, acc_covariance: Sequence[float] | None,
                 every: int, topic: str, joints: Sequence[str]) -> None:
        self.pubs, self.g = pubs, float(g)
        self._rec = StepRecord(joints, acc_covariance)
        self._sl_clock, self._sl_susp, self._sl_floor, self._sl_seat = self._rec.slices
        # the records without the clock's (a step without /clock): everything after the clock message
        self._no_clock = slice(self._sl_clock.stop, None)
        self.batch: StepBatch | None = None
        self._parts: list[bytes] | None = None
        if every > 0:
            from std_msgs.msg import UInt8MultiArray

            pub = node.create_publisher(UInt8MultiArray, topic, _batch_qos())
            pubs["steps"] = pub
            self.batch = StepBatch(pub, every)
            self._parts = self.batch._parts
        self._keys = ("clock", "suspension", "floor_imu", "seat_imu")
        self._p: list[Any] = [None] * 4
        self._n = 0
        self.refresh()

    def refresh(self) -> None:
        """Look up which step topics have matched readers (publish only to those until the next look-up)."""
        self._p = [self.pubs[k].publish if self.pubs[k].get_subscription_count() > 0 else None
                   for k in self._keys]
        self._n = 0

    def publish(self, t_ns: int, m: Any, clock: bool = True) -> None:
        self._n += 1
        if self._n >= self.refresh_every:
            self.refresh()
        g = self.g
        p_clock, p_susp, p_floor, p_seat = self._p
        rec = self._rec.pack(t_ns, m.e, getattr(m, "z_s", math.nan), m.ec, m.seat_vel, m.force,
                             m.floor_acc + g, m.seat_acc + g)
        if clock and p_clock is not None:
            p_clock(rec[self._sl_clock])  # /clock first, then the stamped sensors (docs/graph.md)
        if p_susp is not None:
            # the controller's input next: its reply overlaps the rest of the step (2 cores)
            p_susp(rec[self._sl_susp])
        if p_floor is not None:
            p_floor(rec[self._sl_floor])
        if p_seat is not None:
            p_seat(rec[self._sl_seat])
        parts = self._parts
        if parts is not None:
            parts.append(rec if clock else rec[self._no_clock])
            self.batch.n += 4 if clock else 3  # type: ignore[union-attr]

    def command(self, data: bytes) -> None:
        if self.batch is not None:
            self.batch.add(4, data)

    def step(self) -> None:
        if self.batch is not None:
            self.batch.step()

    def flush(self) -> None:
        if self.batch is not None:
            self.batch.flush()

    def listeners(self, node: str, default: tuple[str, ...]) -> tuple[str, ...]:
        """The plant topics ``node`` subscribes: the batch feed's for recorder and metrics when it is on."""
        return BATCH_LISTENERS if self.batch is not None and node in ("recorder", "metrics") else default


def subscribe_step_batches(node: Any, topic: str, on_batch: Any) -> Any:
    """A raw subscription of the batched feed handing each whole sample to ``on_batch(msg: bytes)`` (it
    iterates :func:`unpack_steps` itself: one Python call per batch instead of one per record)."""
    from std_msgs.msg import UInt8MultiArray

    return node.create_subscription(UInt8MultiArray, topic, on_batch, _batch_qos(), raw=True)


def subscribe_steps(node: Any, topic: str, handlers: dict[str, Any]) -> Any:
    """A raw subscription of the batched feed; each record goes to ``handlers[key](data)`` (keys of
    :data:`STEP_KEYS`; records of other keys are skipped)."""
    table = [handlers.get(k) for k in STEP_KEYS]

    def on_batch(msg: bytes) -> None:
        for key, data in unpack_steps(msg):
            h = table[key] if key < len(table) else None
            if h is not None:
                h(data)

    return subscribe_step_batches(node, topic, on_batch)
