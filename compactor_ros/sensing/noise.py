"""A "real sensor" model (rate, stamp jitter, white noise, bias, saturation, NaN dropouts) and the
streaming resampler that brings such a stream back onto a uniform grid for the ISO weighting filters.

Pure functions over numpy arrays; every random draw comes from a ``numpy.random.Generator``
(``np.random.default_rng(seed)``), so a seed reproduces a stream exactly. Use it to turn a simulated,
perfectly sampled acceleration into what a MEMS accelerometer on a seat would deliver, and feed that to
the controller/metrics in wall-clock mode (docs/sensors.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from compactor_ros.errors import ConfigError

__all__ = [
    "PairedResampler",
    "SensorModel",
    "StreamResampler",
    "add_bias",
    "add_dropouts",
    "add_white_noise",
    "jitter_stamps",
    "resample",
    "saturate",
]


def resample(t: np.ndarray, x: np.ndarray, rate_hz: float, t0: float | None = None,
             t1: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sample the signal ``(t, x)`` on a regular grid at ``rate_hz`` [Hz] by linear interpolation.

    Parameters
    ----------
    t, x
        Source stamps [s] (increasing) and values [any unit].
    rate_hz
        Output rate [Hz]; the grid is ``t0 + k/rate_hz`` within ``[t0, t1]`` (defaults: the source span).

    Returns
    -------
    (t_out, x_out)
        Nominal stamps [s] and values. A rate above the source's Nyquist band adds nothing; below it,
        anti-alias filtering is the sensor's job (MEMS parts low-pass internally) and is left to the caller.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"rate_hz: {rate_hz!r} must be a positive number")
    if t.shape != x.shape or t.ndim != 1 or t.size < 2:
        raise ValueError("t and x must be 1-D arrays of equal length >= 2")
    a = t[0] if t0 is None else float(t0)
    b = t[-1] if t1 is None else float(t1)
    n = math.floor((b - a) * rate_hz + 1e-9) + 1
    tn = a + np.arange(n) / rate_hz
    return tn, np.interp(tn, t, x)


def jitter_stamps(t: np.ndarray, sigma_s: float, rng: np.random.Generator,
                  min_gap_s: float | None = None) -> np.ndarray:
    """Add Gaussian jitter of std ``sigma_s`` [s] to stamps, keeping them strictly increasing.

    Draws are clipped to ±3σ and to less than half the smallest nominal gap (or ``min_gap_s`` [s]),
    so the order of samples never changes. Use the jittered stamps both as the sample instants and as
    ``header.stamp`` (the sensor's clock), so that dt from stamps is the true sampling interval.
    """
    t = np.asarray(t, dtype=float)
    if not (sigma_s >= 0):
        raise ConfigError(f"jitter sigma_s: {sigma_s!r} must be >= 0")
    if sigma_s == 0 or t.size == 0:
        return t.copy()
    gap = float(np.min(np.diff(t))) if t.size > 1 else math.inf
    if min_gap_s is not None:
        gap = min(gap, float(min_gap_s))
    lim = min(3.0 * sigma_s, 0.49 * gap)
    return t + np.clip(rng.normal(0.0, sigma_s, t.size), -lim, lim)


def add_white_noise(x: np.ndarray, density: float, rate_hz: float, rng: np.random.Generator) -> np.ndarray:
    """Add band-limited white noise of one-sided density ``density`` [unit/√Hz] at sampling rate [Hz].

    The per-sample std is ``density·sqrt(rate_hz/2)`` (white from 0 to Nyquist), so a Welch PSD of the
    result shows ``density²`` [unit²/Hz] (e.g. 150 µg/√Hz = 1.47e-3 m/s²/√Hz for a good MEMS part).
    """
    if not (density >= 0):
        raise ConfigError(f"noise density: {density!r} must be >= 0")
    x = np.asarray(x, dtype=float)
    if density == 0:
        return x.copy()
    return x + rng.normal(0.0, density * math.sqrt(rate_hz / 2.0), x.shape)


def add_bias(x: np.ndarray, bias: float) -> np.ndarray:
    """Add a constant offset ``bias`` [unit]."""
    return np.asarray(x, dtype=float) + float(bias)


def saturate(x: np.ndarray, limit: float) -> np.ndarray:
    """Clip to ±``limit`` [unit] (full-scale); ``inf`` leaves the signal alone. NaN stays NaN."""
    if not (limit > 0):
        raise ConfigError(f"saturation limit: {limit!r} must be positive")
    return np.clip(np.asarray(x, dtype=float), -limit, limit)


def add_dropouts(x: np.ndarray, rate_per_s: float, mean_len: int, rate_hz: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Replace bursts of samples by NaN: bursts start as a Poisson process [1/s], lengths geometric.

    Parameters
    ----------
    rate_per_s
        Mean number of dropout bursts per second [1/s].
    mean_len
        Mean burst length [samples], >= 1.
    rate_hz
        Sampling rate [Hz] (converts the burst rate into a per-sample probability).
    """
    if not (rate_per_s >= 0) or int(mean_len) < 1:
        raise ConfigError(f"dropouts: rate {rate_per_s!r}/s must be >= 0 and mean_len {mean_len!r} >= 1")
    y = np.array(x, dtype=float, copy=True)
    if rate_per_s == 0:
        return y
    p = min(1.0, rate_per_s / rate_hz)
    starts = np.flatnonzero(rng.random(y.size) < p)
    lengths = rng.geometric(1.0 / float(mean_len), starts.size)
    for s, n in zip(starts, lengths, strict=True):
        y[s : s + n] = np.nan
    return y


@dataclass(frozen=True)
class SensorModel:
    """A seat/floor accelerometer as seen by the controller: rate, jitter, noise, bias, range, dropouts.

    Parameters
    ----------
    rate_hz
        Output data rate [Hz] (e.g. 500).
    jitter_s
        Std of the stamp jitter [s].
    noise_density
        One-sided white-noise density [m/s²/√Hz].
    bias
        Constant offset [m/s²].
    saturation
        Full-scale [m/s²]; ``inf`` = none.
    dropout_rate
        NaN bursts per second [1/s].
    dropout_len
        Mean burst length [samples].
    """

    rate_hz: float
    jitter_s: float = 0.0
    noise_density: float = 0.0
    bias: float = 0.0
    saturation: float = math.inf
    dropout_rate: float = 0.0
    dropout_len: int = 1

    @classmethod
    def from_config(cls, cfg: Any, prefix: str = "sensing.sensor") -> SensorModel:
        """From ``<prefix>.<field>`` keys of a Config; a missing key raises ConfigError naming it."""
        kw: dict[str, Any] = {}
        for name in cls.__dataclass_fields__:
            v = cfg.get(f"{prefix}.{name}")
            if v is None:
                raise ConfigError(f"missing parameter '{prefix}.{name}' (sensor model)")
            kw[name] = v
        if kw["saturation"] == 0:
            kw["saturation"] = math.inf
        kw["dropout_len"] = int(kw["dropout_len"])
        return cls(**{k: (float(v) if k != "dropout_len" else v) for k, v in kw.items()})

    def apply(self, t: np.ndarray, x: np.ndarray, rng: np.random.Generator,
              offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Turn a finely sampled true signal ``(t, x)`` into ``(stamps, readings)``.

        The true signal is interpolated at the jittered sample instants (the stamps are the instants),
        then bias, noise, saturation and dropouts are applied in that order. ``offset`` [unit] is added
        before saturation, e.g. ``+g`` to produce an IMU's ``linear_acceleration.z`` (REP-145).
        """
        tn, _ = resample(t, x, self.rate_hz)
        ts = jitter_stamps(tn, self.jitter_s, rng)
        ts = ts[(ts >= t[0]) & (ts <= t[-1])]
        y = np.interp(ts, t, x) + offset
        y = add_bias(y, self.bias)
        y = add_white_noise(y, self.noise_density, self.rate_hz, rng)
        y = saturate(y, self.saturation)
        y = add_dropouts(y, self.dropout_rate, self.dropout_len, self.rate_hz, rng)
        return ts, y


class StreamResampler:
    """Streaming linear resampling of a jittered sensor stream onto a uniform grid (wall-clock mode).

    The ISO 2631-1 weighting filters are designed for one fixed rate, while real sensors deliver
    100 Hz–2 kHz with jittered stamps. Each ``push(t, x)`` emits the grid points
    ``t_k = t0 + k/rate_hz`` in ``(t_prev, t]``, linearly interpolated between the previous and this
    sample. Grid points inside a gap longer than ``max_gap_s`` (a stale or faulty stream) are emitted as
    NaN, so that the evaluator counts them as excluded instead of silently bridging the gap.

    Parameters
    ----------
    rate_hz
        Grid rate [Hz] (usually the sensor's nominal rate).
    max_gap_s
        Longest interval between two samples that is still interpolated [s].
    t0
        Grid origin [s]; default: the first sample's stamp.
    """

    def __init__(self, rate_hz: float, max_gap_s: float, t0: float | None = None) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ConfigError(f"rate_hz: {rate_hz!r} must be a positive number")
        if not (max_gap_s > 0):
            raise ConfigError(f"max_gap_s: {max_gap_s!r} must be positive")
        self.rate_hz = float(rate_hz)
        self.max_gap_s = float(max_gap_s)
        self.t0 = t0
        self._k = 0  # next grid index to emit
        self._prev: tuple[float, float] | None = None

    def grid_time(self, k: int) -> float:
        """Stamp of grid point ``k`` [s]."""
        assert self.t0 is not None
        return self.t0 + k / self.rate_hz

    def push(self, t: float, x: float) -> list[tuple[int, float, float]]:
        """Add one sample (stamp [s], value); returns the new grid points as ``(k, t_k, x_k)``.

        A stamp that does not advance is ignored; a non-finite value ends the interpolation
        (the following grid points up to the next finite sample are NaN).
        """
        if not math.isfinite(t):
            return []
        if self.t0 is None:
            self.t0 = float(t)
        if self._prev is not None and t <= self._prev[0]:
            return []
        out: list[tuple[int, float, float]] = []
        if self._prev is None:
            # grid points before the first sample have nothing to interpolate from
            while self.grid_time(self._k) < t - 1e-12:
                self._k += 1
            if abs(self.grid_time(self._k) - t) <= 1e-12:
                out.append((self._k, self.grid_time(self._k), float(x)))
                self._k += 1
            self._prev = (float(t), float(x))
            return out
        tp, xp = self._prev
        bridge = (t - tp) <= self.max_gap_s and math.isfinite(x) and math.isfinite(xp)
        while True:
            tk = self.grid_time(self._k)
            if tk > t + 1e-12:
                break
            if bridge:
                w = (tk - tp) / (t - tp)
                xk = xp + w * (x - xp)
            else:
                xk = float(x) if abs(tk - t) <= 1e-12 and math.isfinite(x) else math.nan
            out.append((self._k, tk, xk))
            self._k += 1
        self._prev = (float(t), float(x))
        return out


class PairedResampler:
    """Two streams (seat and floor IMU) resampled onto one grid and paired by grid index.

    ``push(i, t, x)`` for stream ``i`` in {0, 1} returns the newly complete pairs
    ``(t_k, x0_k, x1_k)`` in grid order; the metrics node feeds them to the comfort accumulator
    (seat, floor) exactly as in lock-step mode.
    """

    def __init__(self, rate_hz: float, max_gap_s: float, t0: float | None = None) -> None:
        self._r = (StreamResampler(rate_hz, max_gap_s, t0), StreamResampler(rate_hz, max_gap_s, t0))
        self._pending: tuple[dict[int, tuple[float, float]], dict[int, tuple[float, float]]] = ({}, {})
        self._next: int | None = None

    def push(self, i: int, t: float, x: float) -> list[tuple[float, float, float]]:
        """Add a sample of stream ``i`` [stamp s, value]; returns the complete pairs ``(t_k, x0, x1)``."""
        r = self._r[i]
        if r.t0 is None:
            other = self._r[1 - i].t0
            r.t0 = other if other is not None else float(t)
        for k, tk, xk in r.push(t, x):
            self._pending[i][k] = (tk, xk)
        if self._next is None:
            common = set(self._pending[0]) & set(self._pending[1])
            if not common:
                return []
            self._next = min(common)
            for p in self._pending:
                for k in [k for k in p if k < self._next]:
                    del p[k]
        out = []
        a, b = self._pending
        while self._next in a and self._next in b:
            (tk, x0), (_, x1) = a.pop(self._next), b.pop(self._next)
            out.append((tk, x0, x1))
            self._next += 1
        return out
