"""Sensor-stream supervision: fault detection, episodes, safe state, and the intervals metrics must exclude.

Pure (no rclpy, no messages, no files). A node feeds every message of one stream into a
:class:`SensorMonitor` (``feed``) and calls ``tick`` from a timer; the monitor answers whether the sample
is usable, whether the controller must be passive (``safe()``), and returns a :class:`FaultEvent` exactly
once when an episode starts and once when it ends, which the node logs and puts on its diagnostics.

Fault kinds: non-finite values (NaN/Inf), a stale stream (no message for ``stale_after_s`` of
receive time), out-of-order or repeated ``header.stamp``, saturation (``|x| >= saturation``) and a stuck
sensor (the same value ``stuck_n`` times in a row). An episode opens at the first bad sample and closes after
``recover_after_n`` consecutive good samples; the whole episode, recovery samples included, is recorded in
:class:`FaultIntervals` (stamp time) so that the evaluator can leave it out.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from compactor_ros.errors import ConfigError

__all__ = [
    "FaultEpisode",
    "FaultEvent",
    "FaultIntervals",
    "FaultKind",
    "MonitorLimits",
    "SensorMonitor",
    "mask_intervals",
    "valid_segments",
]


class FaultKind(str, Enum):
    """What went wrong with a sample or a stream."""

    NONFINITE = "nonfinite"
    STALE = "stale"
    OUT_OF_ORDER = "out_of_order"
    REPEATED = "repeated_stamp"
    SATURATED = "saturated"
    STUCK = "stuck"


class State(str, Enum):
    """Monitor state: OK (data usable) or FAULT (an episode is open)."""

    OK = "OK"
    FAULT = "FAULT"


#: Keys of the proposed ``sensing.monitor`` config block (see :meth:`MonitorLimits.from_config`).
CONFIG_KEYS = ("stale_after_s", "saturation", "stuck_n", "recover_after_n")


@dataclass(frozen=True)
class MonitorLimits:
    """Thresholds of one monitored stream.

    Parameters
    ----------
    stale_after_s
        Longest allowed gap between two received messages [s] (receive clock of ``feed``/``tick``).
    saturation
        Full-scale of the sensor in the units fed [same as the values]; ``|x| >= saturation`` is a
        fault. ``math.inf`` disables the check. For an IMU fed with ``linear_acceleration.z`` (which holds
        z̈ + g, REP-145) this is the sensor's full-scale, gravity included.
    stuck_n
        A value repeated this many times in a row is a stuck sensor [samples]; 0 disables the check.
    recover_after_n
        Consecutive good samples that close an episode [samples], at least 1.
    """

    stale_after_s: float
    saturation: float
    stuck_n: int
    recover_after_n: int

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stale_after_s) and self.stale_after_s > 0):
            raise ConfigError(f"stale_after_s: {self.stale_after_s!r} must be a positive number of seconds")
        if not (self.saturation > 0):  # NaN fails too
            raise ConfigError(f"saturation: {self.saturation!r} must be positive (inf disables)")
        if int(self.stuck_n) != self.stuck_n or self.stuck_n < 0 or self.stuck_n == 1:
            raise ConfigError(f"stuck_n: {self.stuck_n!r} must be 0 (off) or an integer >= 2")
        if int(self.recover_after_n) != self.recover_after_n or self.recover_after_n < 1:
            raise ConfigError(f"recover_after_n: {self.recover_after_n!r} must be an integer >= 1")

    @classmethod
    def from_config(cls, cfg: Any, prefix: str = "sensing.monitor") -> MonitorLimits:
        """Read the limits from a :class:`compactor_ros.config.Config` block ``<prefix>.<key>``.

        A missing key raises :class:`ConfigError` naming it (the block is proposed for
        ``config/compactor.yaml``; see the module docstring of ``compactor_ros.sensing``).
        """
        vals = {}
        for key in CONFIG_KEYS:
            v = cfg.get(f"{prefix}.{key}")
            if v is None:
                raise ConfigError(f"missing parameter '{prefix}.{key}' (sensor fault limits)")
            vals[key] = v
        sat = float(vals["saturation"])
        return cls(
            stale_after_s=float(vals["stale_after_s"]),
            saturation=math.inf if sat == 0 else sat,  # 0 in YAML = no saturation check
            stuck_n=int(vals["stuck_n"]),
            recover_after_n=int(vals["recover_after_n"]),
        )


@dataclass
class FaultEpisode:
    """One fault episode. Times in stamp seconds; ``end_s`` is None while the episode is open.

    ``count`` is the number of bad samples (and stale detections) during the episode, ``kinds`` every
    fault kind seen in it, ``kind`` the one that opened it.
    """

    kind: FaultKind
    start_s: float
    end_s: float | None = None
    count: int = 1
    kinds: set[FaultKind] = field(default_factory=set)
    detected_at_s: float = math.nan  # receive time at which it was detected

    @property
    def open(self) -> bool:
        return self.end_s is None

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind.value,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "count": self.count,
            "kinds": sorted(k.value for k in self.kinds),
        }


@dataclass(frozen=True)
class FaultEvent:
    """Something for the node to log once: ``"fault"`` (episode opened) or ``"recovered"`` (closed)."""

    what: str
    stream: str
    episode: FaultEpisode
    message: str

    @property
    def is_fault(self) -> bool:
        return self.what == "fault"


class FaultIntervals:
    """Stamp-time intervals ``[start, end)`` affected by faults; an open interval extends to +inf."""

    def __init__(self) -> None:
        self._closed: list[tuple[float, float]] = []
        self._open_start: float | None = None

    def open(self, start_s: float) -> None:
        """Start an interval at ``start_s`` [s] (no-op if one is open)."""
        if self._open_start is None:
            self._open_start = float(start_s)

    def close(self, end_s: float) -> None:
        """Close the open interval at ``end_s`` [s] (exclusive)."""
        if self._open_start is not None:
            start = self._open_start
            self._open_start = None
            self._closed.append((start, max(float(end_s), start)))

    def add(self, start_s: float, end_s: float) -> None:
        """Record a closed interval ``[start_s, end_s)`` [s]."""
        if end_s < start_s:
            raise ValueError(f"interval end {end_s} before start {start_s}")
        self._closed.append((float(start_s), float(end_s)))

    @property
    def is_open(self) -> bool:
        return self._open_start is not None

    def intervals(self, until_s: float = math.inf) -> list[tuple[float, float]]:
        """All intervals, merged and sorted; the open one ends at ``until_s`` [s]."""
        iv = list(self._closed)
        if self._open_start is not None:
            iv.append((self._open_start, max(until_s, self._open_start)))
        return _merge(iv)

    def excluded_s(self, t0: float, t1: float) -> float:
        """Length [s] of the intervals that falls inside ``[t0, t1)``."""
        total = 0.0
        for a, b in self.intervals(until_s=t1):
            total += max(0.0, min(b, t1) - max(a, t0))
        return total

    def mask(self, t: Sequence[float] | np.ndarray) -> np.ndarray:
        """Boolean mask, True where a sample stamp ``t`` [s] lies in a fault interval."""
        return mask_intervals(t, self.intervals())

    def __len__(self) -> int:
        return len(self.intervals())


def _merge(iv: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for a, b in sorted(iv):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def mask_intervals(t: Sequence[float] | np.ndarray, intervals: Iterable[tuple[float, float]]) -> np.ndarray:
    """True where ``t`` [s] lies in any half-open interval ``[start, end)`` [s] (samples to exclude).

    Parameters
    ----------
    t
        Sample times [s], any order.
    intervals
        ``(start, end)`` pairs [s]; ``end = inf`` allowed.

    Returns
    -------
    numpy.ndarray
        Boolean array of ``t``'s shape; the evaluator keeps ``~mask``.
    """
    t = np.asarray(t, dtype=float)
    iv = _merge(intervals)
    if not iv:
        return np.zeros(t.shape, dtype=bool)
    starts = np.array([a for a, _ in iv])
    ends = np.array([b for _, b in iv])
    # index of the last interval starting at or before t
    i = np.searchsorted(starts, t, side="right") - 1
    inside = i >= 0
    ic = np.clip(i, 0, None)
    return inside & (t < ends[ic])


def valid_segments(mask: Sequence[bool] | np.ndarray, min_len: int = 1) -> list[slice]:
    """Contiguous runs of ``~mask`` (kept samples) as slices, those shorter than ``min_len`` dropped.

    An offline evaluator can weight each segment from rest and combine them (r.m.s. by
    duration-weighted mean square, VDV by the fourth-power sum, ISO 2631-1 6.3.2) when the
    comfort module offers no masked evaluation.
    """
    m = np.asarray(mask, dtype=bool)
    good = np.concatenate(([False], ~m, [False]))
    edges = np.flatnonzero(np.diff(good.astype(np.int8)))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        if b - a >= min_len:
            out.append(slice(int(a), int(b)))
    return out


class SensorMonitor:
    """Supervise one sensor stream: detect faults, keep episodes, decide the safe state.

    Parameters
    ----------
    name
        Stream name used in messages, e.g. ``"/seat/imu"``.
    limits
        :class:`MonitorLimits`.

    Notes
    -----
    ``feed`` returns ``(usable, event)``: ``usable`` is False for a bad sample and for every sample while
    an episode is open (so the controller outputs zero command, i.e. passive, and the metrics exclude the
    interval); ``event`` is a :class:`FaultEvent` only at an episode's start and end. ``tick(now)``
    detects a stale stream from the receive clock (the node's clock, or wall time in wall-clock mode);
    before the first message the staleness is measured from the first ``tick``. Stamps are compared
    with the previous message's stamp (not the maximum), so a rewind (a looped bag) is one fault episode,
    not a permanent one.
    """

    def __init__(self, name: str, limits: MonitorLimits, action: str = "controller passive") -> None:
        self.name = name
        self.limits = limits
        self.action = action  # what the consumer does with a fault episode, for its log line
        self.intervals = FaultIntervals()
        self.episodes: list[FaultEpisode] = []
        self.n_samples = 0
        self.n_bad = 0
        self.reset()

    def reset(self) -> None:
        """Forget the stream history (not the episodes) and return to OK; an open episode is closed."""
        cur = getattr(self, "_current", None)
        if cur is not None:
            last = getattr(self, "_last_stamp", None)
            end = cur.start_s if last is None else max(cur.start_s, float(np.nextafter(last, math.inf)))
            cur.end_s = end
            self.intervals.close(end)
        self._current: FaultEpisode | None = None
        self._last_stamp: float | None = None
        self._last_good_stamp: float | None = None
        self._last_rx: float | None = None
        self._first_tick: float | None = None
        self._last_values: tuple[float, ...] | None = None
        self._repeat = 0
        self._good_run = 0
        self._stale_flag = False
        #: classification of the last fed sample (None = the sample itself was good)
        self.last_kind: FaultKind | None = None

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> State:
        return State.FAULT if self._current is not None else State.OK

    def safe(self) -> bool:
        """True while the controller must output zero command (passive seat)."""
        return self._current is not None

    @property
    def current(self) -> FaultEpisode | None:
        """The open episode, if any."""
        return self._current

    def summary(self) -> dict[str, Any]:
        """Counters for diagnostics: state, samples, bad samples, episodes, per-kind episode counts."""
        per_kind: dict[str, int] = {}
        for ep in self.episodes:
            per_kind[ep.kind.value] = per_kind.get(ep.kind.value, 0) + 1
        return {
            "stream": self.name,
            "state": self.state.value,
            "samples": self.n_samples,
            "bad_samples": self.n_bad,
            "episodes": len(self.episodes),
            "episodes_by_kind": per_kind,
            "open_kind": self._current.kind.value if self._current else "",
        }

    # ------------------------------------------------------------------ checks
    @staticmethod
    def _as_tuple(values: Sequence[float] | float) -> tuple[float, ...]:
        tv = type(values)
        if tv is float or tv is int:
            return (float(values),)  # the common cases without numpy (≈ 3 µs per sample)
        if tv is tuple:
            try:
                return tuple(map(float, values))  # a flat tuple of numbers, e.g. (e, ė)
            except TypeError:
                pass  # nested: flattened below
        elif isinstance(values, (float, int)):
            return (float(values),)
        return tuple(float(x) for x in np.ravel(np.asarray(values, dtype=float)))

    def classify(self, stamp_s: float, values: Sequence[float] | float) -> FaultKind | None:
        """The fault kind of one sample given the history, without changing the monitor."""
        return self._classify(float(stamp_s), self._as_tuple(values))

    def _classify(self, stamp_s: float, v: tuple[float, ...]) -> FaultKind | None:
        # plain loops, not generators: this runs once per sample on the controller's critical path
        isfinite = math.isfinite
        if not isfinite(stamp_s):
            return FaultKind.NONFINITE
        for x in v:
            if not isfinite(x):
                return FaultKind.NONFINITE
        last = self._last_stamp
        if last is not None and stamp_s <= last:
            return FaultKind.REPEATED if stamp_s == last else FaultKind.OUT_OF_ORDER
        lim = self.limits
        sat = lim.saturation
        for x in v:
            if abs(x) >= sat:
                return FaultKind.SATURATED
        if lim.stuck_n and v == self._last_values and self._repeat + 1 >= lim.stuck_n:
            return FaultKind.STUCK
        return None

    def feed(
        self, stamp_s: float, values: Sequence[float] | float, receive_s: float | None = None
    ) -> tuple[bool, FaultEvent | None]:
        """Check one message.

        Parameters
        ----------
        stamp_s
            ``header.stamp`` [s].
        values
            The sample value(s) [sensor units], e.g. ``linear_acceleration.z`` or ``(e, ė)``.
        receive_s
            Receive time [s] on the clock ``tick`` uses; defaults to ``stamp_s``.

        Returns
        -------
        (usable, event)
            ``usable``: the sample may drive the controller and enter the metrics.
            ``event``: a :class:`FaultEvent` to log, or None.
        """
        stamp_s = float(stamp_s)
        rx = stamp_s if receive_s is None else float(receive_s)
        self.n_samples += 1
        vt = self._as_tuple(values)
        kind = self._classify(stamp_s, vt)
        self.last_kind = kind
        event: FaultEvent | None = None
        self._stale_flag = False
        self._last_rx = rx
        if kind is not FaultKind.NONFINITE:
            self._repeat = self._repeat + 1 if vt == self._last_values else 1
            self._last_values = vt
            # compare the next stamp with this one, even if it went backwards (rewind tolerance)
            self._last_stamp = stamp_s

        if kind is not None:
            self.n_bad += 1
            self._good_run = 0
            if self._current is None:
                # a bad stamp says nothing about when the trouble started: just after the last good one
                bad_stamp = kind in (FaultKind.OUT_OF_ORDER, FaultKind.REPEATED) or not math.isfinite(stamp_s)
                start = self._next_after_good() if bad_stamp else float(stamp_s)
                event = self._open(kind, start, rx)
            else:
                self._current.count += 1
                self._current.kinds.add(kind)
            return False, event

        # a good sample
        if self._current is not None:
            self._good_run += 1
            if self._good_run >= self.limits.recover_after_n:
                event = self._close(float(stamp_s), rx)
                self._last_good_stamp = float(stamp_s)
                return True, event
            return False, None
        self._last_good_stamp = float(stamp_s)
        return True, None

    def tick(self, now_s: float) -> FaultEvent | None:
        """Stale-stream check from a timer [s, receive clock]; returns the opening event, if any."""
        if self._first_tick is None:
            self._first_tick = float(now_s)
        ref = self._last_rx if self._last_rx is not None else self._first_tick
        if now_s - ref <= self.limits.stale_after_s or self._stale_flag:
            return None
        self._stale_flag = True
        self._good_run = 0
        if self._current is not None:
            self._current.count += 1
            self._current.kinds.add(FaultKind.STALE)
            return None
        return self._open(FaultKind.STALE, self._next_after_good(), float(now_s))

    # ------------------------------------------------------------------ episodes
    def _next_after_good(self) -> float:
        if self._last_good_stamp is None:
            return -math.inf
        return float(np.nextafter(self._last_good_stamp, math.inf))

    def _open(self, kind: FaultKind, start_s: float, rx: float) -> FaultEvent:
        ep = FaultEpisode(kind=kind, start_s=start_s, kinds={kind}, detected_at_s=rx)
        self.episodes.append(ep)
        self._current = ep
        self.intervals.open(start_s)
        what = {
            FaultKind.NONFINITE: "non-finite value (NaN/Inf)",
            FaultKind.STALE: f"no message for more than {self.limits.stale_after_s:g} s",
            FaultKind.OUT_OF_ORDER: "stamp older than the previous one",
            FaultKind.REPEATED: "stamp repeated",
            FaultKind.SATURATED: f"|value| >= saturation {self.limits.saturation:g}",
            FaultKind.STUCK: f"value stuck for {self.limits.stuck_n} samples",
        }[kind]
        at = f"{start_s:.6f}" if math.isfinite(start_s) else "start"
        return FaultEvent("fault", self.name, ep,
                          f"{self.name}: sensor fault ({kind.value}: {what}) at t={at} s; {self.action}")

    def _close(self, end_s: float, rx: float) -> FaultEvent:
        ep = self._current
        assert ep is not None
        ep.end_s = end_s
        self.intervals.close(end_s)
        self._current = None
        self._good_run = 0
        start = f"{ep.start_s:.6f}" if math.isfinite(ep.start_s) else "start"
        return FaultEvent("recovered", self.name, ep,
                          f"{self.name}: recovered at t={end_s:.6f} s after {ep.kind.value} "
                          f"(from t={start} s, {ep.count} bad sample(s), kinds "
                          f"{','.join(sorted(k.value for k in ep.kinds))})")
