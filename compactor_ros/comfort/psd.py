"""Welch PSD of ride acceleration, its peak and its maximum below 4 Hz (docs/comfort.md, Welch PSD)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from compactor_ros.comfort.dsp import welch_density
from compactor_ros.errors import ConfigError

__all__ = ["PsdResult", "StreamingWelch", "peak", "peak_below", "welch_psd", "welch_runs"]


@dataclass(frozen=True)
class PsdResult:
    """One-sided PSD ``G`` [m² s⁻³ for m/s² input] at frequencies ``f`` [Hz] and how it was estimated."""

    f: np.ndarray
    G: np.ndarray
    fs: float
    nperseg: int
    noverlap: int
    averages: int
    window: str = "hann"

    @property
    def df(self) -> float:
        """Frequency resolution Δf = fs / nperseg [Hz]."""
        return self.fs / self.nperseg

    def describe(self, signal_name: str = "raw seat acceleration (unweighted)") -> dict:
        """JSON-able description: signal, window, overlap, Δf, number of averages, units."""
        return {
            "signal": signal_name,
            "window": self.window,
            "nperseg": int(self.nperseg),
            "noverlap": int(self.noverlap),
            "overlap": self.noverlap / self.nperseg if self.nperseg else 0.0,
            "df_hz": self.df,
            "averages": int(self.averages),
            "detrend": "constant",
            "scaling": "density (one-sided)",
            "units": "m^2 s^-3",
        }


def segment_lengths(fs: float, segment_s: float, overlap: float, n: int | None = None) -> tuple[int, int]:
    """(nperseg, noverlap) for a segment of ``segment_s`` [s] at ``fs`` [Hz], clipped to ``n`` samples."""
    if not fs > 0:
        raise ConfigError(f"sample rate must be > 0 Hz, got {fs!r}")
    if not 0.0 <= overlap < 1.0:
        raise ConfigError(f"comfort.psd_overlap: must be in [0, 1), got {overlap!r}")
    nperseg = max(1, round(segment_s * fs))
    if n is not None and n < nperseg:
        nperseg = max(1, n)  # short record: one segment of the whole record (coarser Δf)
    return nperseg, math.floor(nperseg * overlap)


def welch_psd(x: np.ndarray, fs: float, *, segment_s: float = 10.0, overlap: float = 0.5) -> PsdResult:
    """Welch PSD with a Hann window, constant detrend per segment, density scaling (docs/comfort.md (Welch
    PSD)).

    Parameters
    ----------
    x
        Signal [m/s²], uniformly sampled.
    fs
        Sample rate [Hz].
    segment_s
        Segment length [s]; Δf = 1/segment_s (10 s → 0.1 Hz). A shorter record uses one segment.
    overlap
        Fraction of a segment shared with the next (0.5 = 50 %).

    Returns
    -------
    PsdResult
        f [Hz], G [m² s⁻³], with nperseg, noverlap and the number of averages.
    """
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        raise ConfigError(f"PSD needs at least 2 samples, got {x.size}")
    nperseg, noverlap = segment_lengths(fs, segment_s, overlap, x.size)
    G = welch_density(x, fs, nperseg, noverlap)
    averages = (x.size - noverlap) // (nperseg - noverlap)
    return PsdResult(np.fft.rfftfreq(nperseg, 1.0 / fs), G, float(fs), nperseg, noverlap, int(averages))


def _periodogram(seg: np.ndarray, fs: float) -> np.ndarray:
    return welch_density(seg, fs, seg.size, 0)


def welch_runs(x: np.ndarray, fs: float, runs: list[tuple[int, int]], *, segment_s: float = 10.0,
               overlap: float = 0.5) -> PsdResult:
    """Welch PSD over several valid stretches ``x[start:stop]`` of one record (gaps excluded).

    Segments never straddle a gap: each run is segmented on its own (Hann, constant detrend, density) and
    the periodograms of all runs are averaged with equal weight, as :func:`welch_psd` averages its
    segments. No run long enough for one segment: one segment of the longest run (first of equals).

    Parameters
    ----------
    x
        Signal [m/s²], uniformly sampled.
    fs
        Sample rate [Hz].
    runs
        (start, stop) index pairs of the valid stretches, in order, non-overlapping.
    segment_s, overlap
        As in :func:`welch_psd`.
    """
    x = np.asarray(x, dtype=float)
    runs = [(int(a), int(b)) for a, b in runs if b > a]
    if sum(b - a for a, b in runs) < 2:
        raise ConfigError("PSD needs at least 2 valid samples")
    if len(runs) == 1:
        a, b = runs[0]
        return welch_psd(x[a:b], fs, segment_s=segment_s, overlap=overlap)
    nperseg, noverlap = segment_lengths(fs, segment_s, overlap)
    step = nperseg - noverlap
    total: np.ndarray | None = None
    count = 0
    for a, b in runs:
        for s0 in range(a, b - nperseg + 1, step):
            p = _periodogram(x[s0 : s0 + nperseg], fs)
            total = p if total is None else total + p
            count += 1
    if total is None:
        a, b = max(runs, key=lambda r: r[1] - r[0])
        if b - a < 2:
            raise ConfigError(f"PSD needs a valid stretch of at least 2 samples, the longest has {b - a}")
        return welch_psd(x[a:b], fs, segment_s=segment_s, overlap=overlap)
    f = np.fft.rfftfreq(nperseg, 1.0 / fs)
    return PsdResult(f, total / count, float(fs), nperseg, noverlap, count)


def peak(f: np.ndarray, G: np.ndarray) -> tuple[float, float]:
    """(f_peak [Hz], G_max [m² s⁻³]) over the whole band, DC bin excluded."""
    if len(G) < 2:
        return float("nan"), float("nan")
    k = 1 + int(np.argmax(G[1:]))
    return float(f[k]), float(G[k])


def peak_below(f: np.ndarray, G: np.ndarray, f_max: float = 4.0) -> tuple[float, float]:
    """Maximum of the PSD below ``f_max`` [Hz]: (f_peak [Hz], G_max [m² s⁻³]) (docs/comfort.md (Welch PSD)).

    Uses the integer bins k = 1 … ⌈f_max/Δf⌉ − 1: DC and f_max itself are excluded, with no floating-point
    edge effects. f_peak = k_max·Δf, resolution ±Δf/2. NaN when no bin lies below ``f_max``.
    """
    if len(f) < 2:
        return float("nan"), float("nan")
    df = float(f[1] - f[0])
    kmax = min(math.ceil(f_max / df - 1e-9) - 1, len(G) - 1)
    if kmax < 1:
        return float("nan"), float("nan")
    k = 1 + int(np.argmax(G[1 : kmax + 1]))
    return float(k * df), float(G[k])


class StreamingWelch:
    """Welch PSD built one sample at a time; equals :func:`welch_psd` of the same samples.

    Memory: one segment of samples plus the running sum of segment periodograms (what Welch needs).
    """

    def __init__(self, fs: float, *, segment_s: float = 10.0, overlap: float = 0.5) -> None:
        self.fs = float(fs)
        self.segment_s = segment_s
        self.overlap = overlap
        self.nperseg, self.noverlap = segment_lengths(fs, segment_s, overlap)
        self.step = self.nperseg - self.noverlap
        self._buf = np.zeros(self.nperseg)
        self._fill = 0          # samples in the buffer
        self._n = 0             # samples seen
        self._sum: np.ndarray | None = None
        self._count = 0
        self._longest: np.ndarray | None = None  # longest completed run shorter than a segment

    def gap(self) -> None:
        """An excluded stretch: the next sample starts a new run, no segment straddles the gap."""
        if self._count == 0 and self._fill and (self._longest is None or self._fill > self._longest.size):
            self._longest = self._buf[: self._fill].copy()
        self._fill = 0

    def add_block(self, x: np.ndarray) -> None:
        """Append samples [m/s²]."""
        x = np.asarray(x, dtype=float).ravel()
        i = 0
        while i < x.size:
            take = min(self.nperseg - self._fill, x.size - i)
            self._buf[self._fill : self._fill + take] = x[i : i + take]
            self._fill += take
            i += take
            if self._fill == self.nperseg:
                self._segment(self._buf)
                self._buf[: self.noverlap] = self._buf[self.step :].copy() if self.noverlap else 0.0
                self._fill = self.noverlap
        self._n += x.size

    def _segment(self, seg: np.ndarray) -> None:
        p = _periodogram(seg, self.fs)
        self._sum = p if self._sum is None else self._sum + p
        self._count += 1

    def result(self) -> PsdResult:
        """The PSD of all samples so far (a record shorter than a segment: one segment of all of it)."""
        if self._count == 0:
            if self._n < 2:
                raise ConfigError(f"PSD needs at least 2 samples, got {self._n}")
            seg = self._buf[: self._fill]
            if self._longest is not None and self._longest.size >= seg.size:
                seg = self._longest
            if seg.size < 2:
                raise ConfigError(f"PSD needs a valid stretch of at least 2 samples, got {seg.size}")
            return welch_psd(seg, self.fs, segment_s=self.segment_s, overlap=self.overlap)
        f = np.fft.rfftfreq(self.nperseg, 1.0 / self.fs)
        assert self._sum is not None
        return PsdResult(f, self._sum / self._count, self.fs, self.nperseg, self.noverlap, self._count)
