"""A "real sensor" model: rate resampling, stamp jitter, white noise, bias, saturation, NaN dropouts.

Pure functions over numpy arrays; every random draw comes from a ``numpy.random.Generator``
(``np.random.default_rng(seed)``), so a seed reproduces a stream exactly. Use it to turn a simulated,
perfectly sampled acceleration into what a MEMS accelerometer on a seat would deliver, and feed that to
the controller/metrics in wall-clock mode (issue 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from compactor_ros.errors import ConfigError

__all__ = [
    "SensorModel",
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
