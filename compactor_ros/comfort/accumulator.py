"""Streaming ISO 2631-1 evaluation, one sample at a time: :class:`ComfortAccumulator` (metrics node, sim).

It reduces the signal to the same running sums as the offline :func:`compactor_ros.comfort.metrics.evaluate`
(Σa², Σa_w², Σa_w⁴, max|a_w|, MTVV, Welch PSD) and shares its finishing step; the conventions (filter from
rest, excluded samples, MTVV method) are those of comfort/metrics.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from compactor_ros.comfort.checks import ChannelChecker, rate_findings
from compactor_ros.comfort.metrics import ComfortResult, _exclusion, _finish, _Sums
from compactor_ros.comfort.psd import StreamingWelch
from compactor_ros.comfort.settings import comfort_settings
from compactor_ros.comfort.weightings import Weighting, weighting
from compactor_ros.errors import ConfigError

__all__ = ["ComfortAccumulator"]


class _Channel:
    """Biquad cascade + running sums of one weighted channel (O(1) per sample)."""

    def __init__(self, w: Weighting, fs: float, tau: float) -> None:
        self.biquads = [st.biquad for st in w.stages(fs)]
        self.ntau = max(1, round(tau * fs))
        self.ring = [0.0] * self.ntau       # a_w² of the last n_τ samples (linear running r.m.s.)
        self.pos = 0
        self.win = 0.0                      # Σ ring
        self.alpha = math.exp(-1.0 / (fs * tau))
        self.gain = 1.0 / (fs * tau)
        self.expo = 0.0                     # exponential running mean square (eq. 3)
        self.n = 0
        self.sum2 = 0.0
        self.sum4 = 0.0
        self.max_abs = 0.0
        self.mtvv2_lin = 0.0
        self.mtvv2_exp = 0.0

    def filter(self, u: float) -> float:
        """Advance the weighting filter only (an excluded sample fed with the held input)."""
        for bq in self.biquads:             # transposed direct form II, inlined
            y = bq.b0 * u + bq.z1
            bq.z1 = bq.b1 * u - bq.a1 * y + bq.z2
            bq.z2 = bq.b2 * u - bq.a2 * y
            u = y
        return u

    def restart_window(self) -> None:
        """Restart the running r.m.s. (linear ring and exponential mean) after an excluded stretch."""
        self.ring = [0.0] * self.ntau
        self.pos = 0
        self.win = 0.0
        self.expo = 0.0

    def add(self, u: float) -> float:
        u = self.filter(u)
        sq = u * u
        self.n += 1
        self.sum2 += sq
        self.sum4 += sq * sq
        if abs(u) > self.max_abs:
            self.max_abs = abs(u)
        p = self.pos
        self.win += sq - self.ring[p]
        self.ring[p] = sq
        p += 1
        if p == self.ntau:
            p = 0
            self.win = math.fsum(self.ring)  # cancel round-off drift once per window
        self.pos = p
        m = self.win / self.ntau
        if m > self.mtvv2_lin:
            self.mtvv2_lin = m
        self.expo = self.alpha * self.expo + self.gain * sq
        if self.expo > self.mtvv2_exp:
            self.mtvv2_exp = self.expo
        return u

    def running(self, method: str) -> float:
        return math.sqrt(max(self.win / self.ntau, 0.0) if method == "linear" else self.expo)


class ComfortAccumulator:
    """Streaming ISO 2631-1 evaluation, one sample at a time (for the metrics node and ``compactor sim``).

    The weighting is the prewarped biquad cascade of :meth:`Weighting.sos`, started from rest. Memory is
    O(1) in the record length except the Welch PSD (one segment plus the averaged periodogram) and the
    linear running r.m.s. ring (τ·fs values). ``result()`` equals :func:`evaluate` of the same samples within
    0.5 % (the digital/analog difference, docs/comfort.md (digital realisation)).

    Parameters
    ----------
    fs
        Sample rate [Hz].
    cfg
        The evaluation settings: a :class:`~compactor_ros.comfort.settings.ComfortSettings` or a Config
        (its ``comfort`` section); None uses the standard defaults of ``ComfortSettings()``.
    with_floor
        Also weight a cab-floor signal passed to :meth:`add` (SEAT value).
    """

    _FLUSH = 2048

    def __init__(self, fs: float, *, cfg: Any = None, with_floor: bool = False) -> None:
        if not fs > 0 or not math.isfinite(fs):
            raise ConfigError(f"sample rate must be a positive number [Hz], got {fs!r}")
        self.cfg = cfg
        self.settings = c = comfort_settings(cfg)
        self.fs = float(fs)
        self.weighting = weighting(c.weighting)
        self._rate = rate_findings(self.fs, self.weighting)   # refused here (ValidityError) when too low
        self.tau = c.running_tau_s
        self.method = c.running_method
        self.with_floor = with_floor
        self._seat = _Channel(self.weighting, self.fs, self.tau)
        self._floor = _Channel(self.weighting, self.fs, self.tau) if with_floor else None
        self._welch = StreamingWelch(self.fs, segment_s=c.psd_segment_s, overlap=c.psd_overlap)
        self._pending: list[float] = []
        self._pending_floor: list[float] = []
        self._check = ChannelChecker(self.fs, "seat")   # fed in the Welch blocks (docs/validity.md)
        self._check_floor = ChannelChecker(self.fs, "floor", ("seat",)) if with_floor else None
        self._sum_a = 0.0
        self._sum_a2 = 0.0
        self._sum_f = 0.0           # the floor's plain sum: its mean for the offset check (GRAVITY_MEAN)
        self._last_a = 0.0          # last valid inputs: fed to the filter over an excluded stretch
        self._last_f = 0.0
        self._in_gap = False
        self._excluded = 0

    @property
    def samples(self) -> int:
        """Samples added so far."""
        return self._seat.n

    @property
    def excluded_samples(self) -> int:
        """Samples added with ``valid=False`` so far."""
        return self._excluded

    def add(self, a: float, floor: float | None = None, valid: bool = True) -> float:
        """Add one seat sample ``a`` [m/s², gravity excluded] (and a floor sample); returns a_w(t) [m/s²].

        ``valid=False`` excludes the sample (it may be NaN): the filter is fed the last valid input, no
        metric sees it, and the running r.m.s. and the Welch segmentation restart at the next valid sample.
        """
        if not valid:
            self._excluded += 1
            if not self._in_gap:
                self._in_gap = True
                self._flush()
                self._welch.gap()
            if self._floor is not None:
                self._floor.filter(self._last_f)
            return self._seat.filter(self._last_a)
        a = float(a)
        if not math.isfinite(a):
            raise ConfigError(f"seat acceleration sample is not finite: {a!r}")
        if self._floor is not None:
            if floor is None:
                raise ConfigError("ComfortAccumulator(with_floor=True).add() needs a floor sample")
            f = float(floor)
            if not math.isfinite(f):
                raise ConfigError(f"floor acceleration sample is not finite: {f!r}")
        if self._in_gap:
            self._in_gap = False
            self._seat.restart_window()
            if self._floor is not None:
                self._floor.restart_window()
        self._last_a = a
        self._sum_a += a
        self._sum_a2 += a * a
        self._pending.append(a)
        if len(self._pending) >= self._FLUSH:
            self._flush()
        if self._floor is not None:
            self._last_f = f
            self._sum_f += f
            self._pending_floor.append(f)
            self._floor.add(f)
        return self._seat.add(a)

    def add_block(self, a: Sequence[float] | np.ndarray,
                  floor: Sequence[float] | np.ndarray | None = None,
                  valid: Sequence[bool] | np.ndarray | None = None) -> None:
        """Add many samples; same result as calling :meth:`add` for each."""
        fl = None if floor is None else np.asarray(floor, float)
        ok = None if valid is None else np.asarray(valid, bool)
        for i, v in enumerate(np.asarray(a, float)):
            self.add(v, None if fl is None else fl[i], True if ok is None else bool(ok[i]))

    def _flush(self) -> None:
        if self._pending:
            block = np.asarray(self._pending)
            self._welch.add_block(block)
            self._check.add(block)
            self._pending.clear()
        if self._pending_floor and self._check_floor is not None:
            self._check_floor.add(np.asarray(self._pending_floor))
            self._pending_floor.clear()

    def reset(self) -> None:
        """Forget everything; the filter returns to rest."""
        self.__init__(self.fs, cfg=self.cfg, with_floor=self.with_floor)  # type: ignore[misc]

    def snapshot(self) -> dict[str, Any]:
        """Running values so far (cheap, for 1 Hz publishing): a_w, VDV, MTVV, crest factor, running r.m.s."""
        ch = self._seat
        n = ch.n
        dt = 1.0 / self.fs
        if n == 0:
            return {"samples": 0, "duration_s": 0.0, "a_w": None, "vdv": None, "mtvv": None,
                    "crest_factor": None, "running_rms": None, "a_rms": None, "seat_value": None}
        a_w = math.sqrt(ch.sum2 / n)
        mtvv2 = ch.mtvv2_lin if self.method == "linear" else ch.mtvv2_exp
        out: dict[str, Any] = {
            "samples": n,
            "duration_s": n * dt,
            "a_rms": math.sqrt(self._sum_a2 / n),
            "a_w": a_w,
            "vdv": (ch.sum4 * dt) ** 0.25,
            "mtvv": math.sqrt(mtvv2),
            "mtvv_method": self.method,
            "crest_factor": ch.max_abs / a_w if a_w > 0 else None,
            "running_rms": ch.running(self.method),
            "seat_value": None,
        }
        if self._floor is not None and self._floor.n:
            fa = math.sqrt(self._floor.sum2 / self._floor.n)
            out["seat_value"] = 100.0 * a_w / fa if fa > 0 else None
        return out

    def result(self, exposure_hours: float | None = None) -> ComfortResult:
        """Full :class:`ComfortResult` of the samples so far (needs ≥ 2 samples)."""
        ch = self._seat
        if ch.n < 2:
            raise ConfigError(f"need at least 2 samples to evaluate, got {ch.n}")
        self._flush()
        s = _Sums(ch.n, self._sum_a, self._sum_a2, ch.sum2, ch.sum4, ch.max_abs,
                  math.sqrt(ch.mtvv2_lin), math.sqrt(ch.mtvv2_exp))
        fl = None
        if self._floor is not None:
            f = self._floor
            fl = _Sums(f.n, self._sum_f, 0.0, f.sum2, f.sum4, f.max_abs, 0.0, 0.0)
        found = list(self._rate) + self._check.findings()
        if self._check_floor is not None:
            found += self._check_floor.findings()
        return _finish(self.settings, self.fs, self.weighting, s, self._welch.result(), exposure_hours, fl,
                       findings=found, evaluation="streaming biquad cascade (bilinear, prewarped)",
                       **_exclusion(self._excluded, self.fs, ch.n))
