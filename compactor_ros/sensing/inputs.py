"""Node input adapters: what the controller and metrics nodes make of their sensor streams. Pure numerics.

:class:`SeatInputs` (controller): supervised (e, ė) from the deflection sensor or estimated from the seat
and floor IMUs, or None = safe state (zero command). :class:`MetricsInputs` (metrics): gravity-free seat
(and, when there is one, floor) samples with a validity flag, paired by stamp in lock-step or resampled by
their stamps onto a uniform grid in live mode. Both compose the stream supervision of
:mod:`compactor_ros.sensing.faults` (docs/sensors.md).
"""

from __future__ import annotations

import math
from typing import Any

from compactor_ros.sensing.estimator import DeflectionEstimator
from compactor_ros.sensing.faults import FaultEvent, MonitorLimits, SensorMonitor, _merge

__all__ = ["MetricsInputs", "Sample", "SeatInputs"]


class SeatInputs:
    """The controller's view of real sensors: supervised (e, ė), or None = command zero (passive).

    Composes one :class:`~compactor_ros.sensing.faults.SensorMonitor` per input stream with, when no
    deflection sensor exists, a :class:`DeflectionEstimator` on seat − floor acceleration. A node calls
    :meth:`suspension` (deflection-sensor mode) or :meth:`floor_imu` / :meth:`seat_imu` (estimate mode)
    from its callbacks and :meth:`tick` from a timer, logs the returned events (one per episode start
    and end), and publishes ``u = 0`` whenever the returned inputs are None. After a recovery
    ``take_reset()`` is True once: the node then resets the controller, so the PID integral and dt do
    not bridge the fault.

    Parameters
    ----------
    limits
        Fault limits for every stream.
    estimator
        None: deflection-sensor mode (/seat/suspension). Else estimate mode from the two IMUs, whose
        ``linear_acceleration.z`` (gravity included) is fed as is: both carry g, the difference drops it.
    names
        Stream names for messages and diagnostics: (suspension, seat IMU, floor IMU).
    """

    def __init__(self, limits: Any, estimator: DeflectionEstimator | None = None,
                 names: tuple[str, str, str] = ("/seat/suspension", "/seat/imu", "/cab_floor/imu")) -> None:
        self.estimator = estimator
        if estimator is None:
            self.monitors = {"suspension": SensorMonitor(names[0], limits)}
        else:
            self.monitors = {"seat": SensorMonitor(names[1], limits),
                             "floor": SensorMonitor(names[2], limits)}
        self._floor: float | None = None
        self._floor_t: float | None = None
        self._floor_dt: float | None = None
        self._reset_pending = False

    def _floor_fresh(self, t: float) -> bool:
        """The held floor sample may pair with a seat sample at ``t``: at most 1.5 floor periods old.

        Pairing a seat sample with an old floor value (a silent floor IMU, before it is declared
        stale) would put the floor's own motion into a_rel; such seat samples are skipped and the
        estimator bridges them (or restarts after ``max_gap_s``).
        """
        if self._floor is None or self._floor_t is None or self._floor_dt is None:
            return False
        return abs(t - self._floor_t) <= 1.5 * self._floor_dt

    def _events(self, evs: list[Any]) -> list[Any]:
        out = [e for e in evs if e is not None]
        if any(not e.is_fault for e in out) and not self.safe():
            self._reset_pending = True
        return out

    def safe(self) -> bool:
        """True while any monitored stream is in a fault episode."""
        return any(m.safe() for m in self.monitors.values())

    def take_reset(self) -> bool:
        """True once after the last fault episode ended (reset the controller then)."""
        r, self._reset_pending = self._reset_pending, False
        return r

    def suspension(self, t: float, e: float, ec: float, receive_s: float | None = None
                   ) -> tuple[tuple[float, float] | None, list[Any]]:
        """Deflection-sensor sample (stamp [s], e [m], ė [m/s]) → ((e, ė) or None, events)."""
        ok, ev = self.monitors["suspension"].feed(t, (e, ec), receive_s)
        events = self._events([ev])
        return ((e, ec) if ok and not self.safe() else None), events

    def floor_imu(self, t: float, a: float, receive_s: float | None = None) -> list[Any]:
        """Floor accelerometer sample (stamp [s], a [m/s²]); it is paired with the next seat sample."""
        mon = self.monitors["floor"]
        _ok, ev = mon.feed(t, a, receive_s)
        # a good sample is used even while the episode is still recovering
        if mon.last_kind is None:
            if self._floor_t is not None and t > self._floor_t:
                self._floor_dt = t - self._floor_t
            self._floor, self._floor_t = float(a), float(t)
        else:
            self._floor = None
        return self._events([ev])

    def seat_imu(self, t: float, a: float, receive_s: float | None = None
                 ) -> tuple[tuple[float, float] | None, list[Any]]:
        """Seat accelerometer sample → ((e_hat, ė_hat) or None, events); None until the estimator settles.

        The latest good floor sample is paired with it (zero-order hold of the floor stream) if it is at
        most 1.5 floor periods away from ``t``.
        """
        assert self.estimator is not None, "seat_imu() is for estimate mode"
        mon = self.monitors["seat"]
        _ok, ev = mon.feed(t, a, receive_s)
        events = self._events([ev])
        if mon.last_kind is not None or not self._floor_fresh(t):
            return None, events
        # good samples keep the estimator running through an episode's recovery count
        e, ec = self.estimator.update(t, a, self._floor)
        if self.safe() or not self.estimator.settled(t):
            return None, events
        return (e, ec), events

    def tick(self, now_s: float) -> list[Any]:
        """Stale checks of every stream [receive clock, s]; returns the events to log."""
        return self._events([m.tick(now_s) for m in self.monitors.values()])

    def summary(self) -> dict[str, Any]:
        """Per-stream diagnostics (state, counts, episodes) plus the overall safe flag."""
        out: dict[str, Any] = {"safe": self.safe()}
        for key, m in self.monitors.items():
            out[key] = m.summary()
        if self.estimator is not None:
            out["estimator_corner_hz"] = self.estimator.corner_hz
        return out


#: One paired output sample of :class:`MetricsInputs`: (t [s], a_seat, a_floor [m/s²], valid).
Sample = tuple[float, float, float, bool]


class MetricsInputs:
    """The metrics node's view of two real IMU streams: paired, gravity-free samples with a validity flag.

    ``rate_hz`` None (lock-step/sim mode): stamps lie on the exchange grid and samples are paired by
    equal stamp. ``rate_hz`` given (wall-clock mode): both streams are resampled by their stamps onto one
    uniform grid (:class:`~compactor_ros.sensing.noise.PairedResampler`). Every output sample is
    ``(t [s], a_seat [m/s²], a_floor [m/s²], valid)``; ``valid`` is False inside a fault interval of either
    stream (or where a gap left NaN), and the evaluator must leave such samples out of every metric
    (``ComfortAccumulator.add(..., valid=...)``). Fault events (one per episode start and end) are
    collected in :attr:`events` for the node to log as warnings. With no floor stream (``names[1]``
    None: a seat IMU alone, live mode) ``a_floor`` is NaN and every output follows the seat stream.

    Parameters
    ----------
    limits
        Fault limits for both streams.
    gravity
        g [m/s²], subtracted from ``linear_acceleration.z`` (REP-145).
    rate_hz
        Grid rate for wall-clock mode [Hz]; None for lock-step pairing by stamp.
    names
        Stream names (seat, floor); floor None = seat only.
    """

    def __init__(self, limits: MonitorLimits, gravity: float, rate_hz: float | None = None,
                 names: tuple[str, str | None] = ("/seat/imu", "/cab_floor/imu")) -> None:
        from compactor_ros.sensing.noise import PairedResampler, StreamResampler

        self.g = float(gravity)
        self.with_floor = names[1] is not None
        excluded = "interval excluded from the metrics"
        self.monitors: tuple[SensorMonitor, ...] = (
            (SensorMonitor(names[0], limits, excluded), SensorMonitor(str(names[1]), limits, excluded))
            if self.with_floor else (SensorMonitor(names[0], limits, excluded),))
        self._pairer: Any = None
        if rate_hz is not None:
            self._pairer = (PairedResampler(rate_hz, limits.stale_after_s) if self.with_floor
                            else StreamResampler(rate_hz, limits.stale_after_s))
        self._by_stamp: tuple[dict[float, tuple[float, bool]], dict[float, tuple[float, bool]]] = ({}, {})
        self.events: list[FaultEvent] = []
        self.n_valid = 0
        self.n_invalid = 0
        self.n_unpaired = 0  # lock-step: samples whose partner never came

    def _push(self, i: int, t: float, z: float, receive_s: float | None) -> list[Sample]:
        ok, ev = self.monitors[i].feed(t, z, receive_s)
        if ev is not None:
            self.events.append(ev)
        a = z - self.g
        if not self.with_floor:
            if self._pairer is None:
                out = [(t, a, math.nan, ok)]
            else:
                out = [(tk, xk, math.nan, math.isfinite(xk) and not self.monitors[0].intervals.mask([tk])[0])
                       for _k, tk, xk in self._pairer.push(t, a if math.isfinite(a) else math.nan)]
        elif self._pairer is None:
            own, other = self._by_stamp[i], self._by_stamp[1 - i]
            if t in other:
                a_o, ok_o = other.pop(t)
                pair = (a, a_o) if i == 0 else (a_o, a)
                out = [(t, pair[0], pair[1], ok and ok_o)]
                # a stamp that the other stream never delivered cannot be paired any more
                for d in (own, other):
                    for old in [s for s in d if s < t]:
                        del d[old]
                        self.n_unpaired += 1
            else:
                own[t] = (a, ok)
                out = []
        else:
            out = []
            for tk, x0, x1 in self._pairer.push(i, t, a if math.isfinite(a) else math.nan):
                bad = (not (math.isfinite(x0) and math.isfinite(x1))
                       or any(m.intervals.mask([tk])[0] for m in self.monitors))
                out.append((tk, x0, x1, not bad))
        for *_, valid in out:
            if valid:
                self.n_valid += 1
            else:
                self.n_invalid += 1
        return out

    def seat(self, t: float, z: float, receive_s: float | None = None) -> list[Sample]:
        """A seat IMU sample (stamp [s], ``linear_acceleration.z`` [m/s²]) → completed output samples."""
        return self._push(0, t, z, receive_s)

    def floor(self, t: float, z: float, receive_s: float | None = None) -> list[Sample]:
        """A floor IMU sample → completed output samples (ignored without a floor stream)."""
        if not self.with_floor:
            return []
        return self._push(1, t, z, receive_s)

    def tick(self, now_s: float) -> list[FaultEvent]:
        """Stale checks [receive clock, s]; the events are also appended to :attr:`events`."""
        evs = [e for e in (m.tick(now_s) for m in self.monitors) if e is not None]
        self.events.extend(evs)
        return evs

    def pop_events(self) -> list[FaultEvent]:
        """The events since the last call (log each once)."""
        evs, self.events = self.events, []
        return evs

    def intervals(self, until_s: float = math.inf) -> list[tuple[float, float]]:
        """Fault intervals of either stream, merged [s]."""
        return _merge([iv for m in self.monitors for iv in m.intervals.intervals(until_s)])

    def summary(self) -> dict[str, Any]:
        """For the final metrics summary: excluded samples and intervals, episodes per stream."""
        return {
            "valid_samples": self.n_valid,
            "excluded_samples": self.n_invalid,
            "unpaired_samples": self.n_unpaired,
            "excluded_intervals": [[a, b] for a, b in self.intervals()],
            "fault_episodes": {m.name: [ep.to_dict() for ep in m.episodes] for m in self.monitors},
        }
