"""Checks of an acceleration record before its numbers become verdicts (docs/validity.md).

What a careful experimentalist looks at before trusting an ISO 2631-1 number, as functions over arrays:

- :func:`rate_findings` — can the sample rate carry the weighting's band? Refused (:class:`ValidityError`)
  below the upper −3 dB frequency of the weighting, warned below the top of the ISO 2631-1 range (80 Hz).
- :func:`duration_findings` — is the record long enough for the running r.m.s. (MTVV, τ), the VDV ratio,
  the daily-exposure extrapolation and the PSD resolution asked? Refused below one τ.
- :class:`ChannelChecker` / :func:`channel_findings` — saturation (flat runs at the extremes, entered
  steeply: an overloaded sensor, ISO 8041-1 overload indication), a dead channel (no variation above any
  accelerometer's noise floor), stuck stretches (the same value for ≥ 0.1 s). Fed in blocks (the metrics
  node's stream) or at once (offline); the result does not depend on the block sizes.
- :func:`mean_findings` — a mean that says the units or the gravity handling are wrong (≈ 1: a record in g;
  > g/2: gravity still included).

Thresholds are named constants, each with its reason in docs/validity.md. Pure numpy; findings are
:class:`compactor_ros.validity.Finding`.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from compactor_ros.validity import EXPOSURE_VERDICTS, ValidityError, finding

__all__ = [
    "AW_PLAUSIBLE_MAX",
    "BAND_TOP_HZ",
    "CLIP_SLOPE_FACTOR",
    "DEAD_STD",
    "MIN_RECORD_TAUS",
    "PSD_MIN_AVERAGES",
    "ChannelChecker",
    "channel_findings",
    "duration_findings",
    "level_findings",
    "mean_findings",
    "rate_findings",
    "rate_limits",
]

#: Top of the frequency range each weighting evaluates (ISO 2631-1 1 / Table 1: 0.5–80 Hz for health,
#: comfort and perception; 0.1–0.5 Hz for motion sickness, Wf) [Hz].
BAND_TOP_HZ = {"Wk": 80.0, "Wd": 80.0, "Wc": 80.0, "We": 80.0, "Wj": 80.0, "Wf": 0.5}
#: A record shorter than this many running-r.m.s. integration times τ gives no verdict: MTVV and MTVV/a_w
#: rest on fewer than 10 independent windows, and A(8) would extrapolate seconds to a working day.
MIN_RECORD_TAUS = 10.0
#: Fewer Welch averages than this: the PSD (and its peak below 4 Hz) has a random error above ±58 %
#: (1/√n for n averages of Hann segments at 50 % overlap, roughly).
PSD_MIN_AVERAGES = 3
#: Standard deviation below which a channel is dead [m/s²]: below the noise floor of any accelerometer used
#: for whole-body vibration (MEMS and piezoelectric seat pads: 1e-3 to 1e-2 m/s² r.m.s.).
DEAD_STD = 1e-4
#: A run of identical consecutive values at least this long is a stuck stretch [s] (and at least
#: STUCK_MIN_SAMPLES samples): a live sensor's noise changes its value every sample.
STUCK_MIN_S = 0.1
STUCK_MIN_SAMPLES = 5
#: Stuck stretches covering more than this fraction of the record make it invalid (else a warning).
STUCK_INVALID_FRACTION = 0.05
#: A run at the record's maximum (or minimum) is a clip when the step into it is at least this fraction of
#: the mean |Δx| of the record: a natural peak is approached with a slope near zero, a saturated sensor
#: stops a signal that was still moving. Saturated: at least CLIP_MIN_RUNS such runs, or one of at least
#: CLIP_LONG_RUN samples.
CLIP_SLOPE_FACTOR = 0.5
CLIP_MIN_RUNS = 2
CLIP_LONG_RUN = 5
#: Entering steps kept per rail (more runs at one exact value than this: saturated whatever their steps).
_MAX_RUNS_KEPT = 100_000
#: A weighted r.m.s. above this is no seated whole-body vibration [m/s²]: about 1 g r.m.s., whose peaks
#: lift the body off the seat, and beyond ISO 2631-1 Annex B's guidance (its caution zone ends near
#: 6 m/s² for 10 min); mm/s² or cm/s² read as m/s², or a peak given as an r.m.s., land here.
AW_PLAUSIBLE_MAX = 10.0
#: A mean within this of 1 (in the record's unit) with gravity removed, or of 1 + 1 g... : a record in g.
G_UNIT_TOL = 0.15


@functools.lru_cache(maxsize=32)
def rate_limits(weighting: Any) -> tuple[float, float]:
    """(refuse below, warn below) for the Nyquist frequency fs/2 [Hz] of a weighting: the upper −3 dB
    frequency of |W| (capped at the band top), and the top of the ISO 2631-1 range the weighting covers.
    Computed once per weighting (a frozen, hashable Annex A parameter set): 2 ms of every evaluation."""
    top = BAND_TOP_HZ.get(weighting.name, 80.0)
    f = np.geomspace(0.01, 400.0, 40_000)
    m = weighting.magnitude(f)
    upper = float(f[np.flatnonzero(m >= m.max() / math.sqrt(2.0))[-1]])
    return min(upper, top), top


def level_findings(a_w: float, source: str = "seat",
                   hint: str = "say the unit (the header's [mm/s2], --units)") -> list[Any]:
    """VALUE_IMPLAUSIBLE (warning) when the weighted r.m.s. ``a_w`` [m/s²] exceeds AW_PLAUSIBLE_MAX."""
    if not a_w > AW_PLAUSIBLE_MAX:
        return []
    return [finding("VALUE_IMPLAUSIBLE",
                    f"{source}: a_w {a_w:.4g} m/s² > {AW_PLAUSIBLE_MAX:g} m/s² (about 1 g r.m.s.: no seated "
                    "whole-body vibration reaches it): values in mm/s² or cm/s² read as m/s², or a peak "
                    f"given as an r.m.s.? If so, {hint}",
                    value=a_w, limit=AW_PLAUSIBLE_MAX, unit="m/s²", source=source,
                    clause="ISO 2631-1 Annex B; product rule")]


def rate_findings(fs: float, weighting: Any, source: str = "seat") -> list[Any]:
    """Sample-rate checks: ValidityError RATE_TOO_LOW when fs/2 is below the weighting's upper −3 dB
    frequency (the record cannot hold the band the weighting passes with more than half its power); a
    RATE_BAND_TRUNCATED warning when fs/2 is below the top of the ISO band (80 Hz for Wk)."""
    refuse, top = rate_limits(weighting)
    nyq = fs / 2.0
    if nyq < refuse:
        raise ValidityError(
            "RATE_TOO_LOW",
            f"{source}: sample rate {fs:.4g} Hz is too low for {weighting.name}: its Nyquist frequency "
            f"{nyq:.4g} Hz is below {refuse:.3g} Hz, the upper -3 dB frequency of {weighting.name}; need "
            f"fs >= {2 * refuse:.3g} Hz (>= {2 * top:g} Hz for the whole ISO 2631-1 band). If the time "
            "column is not in seconds, say its unit (--time-unit)")
    if nyq < top:
        return [finding("RATE_BAND_TRUNCATED",
                        f"{source}: fs {fs:.4g} Hz carries {weighting.name} only to {nyq:.4g} Hz (fs/2) of "
                        f"the ISO 2631-1 range's {top:g} Hz: content above {nyq:.4g} Hz is missing (or "
                        f"aliased), a_w reads low; fs >= {2 * top:g} Hz carries the band",
                        value=fs, limit=2 * top, unit="Hz", source=source,
                        clause="ISO 2631-1 1 (0.5-80 Hz); ISO 8041-1 frequency range")]
    return []


def duration_findings(duration_s: float, tau_s: float, psd_segment_s: float, psd_averages: int,
                      psd_df_hz: float, source: str = "seat") -> list[Any]:
    """Record-length checks: ValidityError RECORD_TOO_SHORT below one τ; invalid below MIN_RECORD_TAUS·τ
    (MTVV, the VDV ratio and the exposure verdicts); PSD_RESOLUTION when the record is shorter than one
    segment; PSD_FEW_AVERAGES below PSD_MIN_AVERAGES averages."""
    out = []
    if duration_s < tau_s:
        raise ValidityError(
            "RECORD_TOO_SHORT",
            f"{source}: record {duration_s:.4g} s is shorter than one running r.m.s. window (tau = "
            f"{tau_s:g} s, ISO 2631-1 6.3.1): nothing can be evaluated")
    need = MIN_RECORD_TAUS * tau_s
    if duration_s < need * (1.0 - 1e-3):   # a 10 s run resampled to 9999 samples is 10 s
        out.append(finding(
            "RECORD_TOO_SHORT",
            f"{source}: record {duration_s:.4g} s < {need:g} s ({MIN_RECORD_TAUS:g} x tau = {tau_s:g} s): "
            "MTVV and the basic-method ratios rest on too few running-r.m.s. windows and A(8) would "
            "extrapolate seconds to a day; no verdict",
            value=duration_s, limit=need, unit="s", source=source,
            clause="ISO 2631-1 6.3.1, 6.3.3; product rule"))
    if duration_s < psd_segment_s:
        out.append(finding(
            "PSD_RESOLUTION",
            f"{source}: record {duration_s:.4g} s is shorter than the PSD segment {psd_segment_s:g} s: the "
            f"PSD is one segment with df = {psd_df_hz:.3g} Hz, not the {1.0 / psd_segment_s:.3g} Hz asked "
            "(comfort.psd_segment_s)",
            value=duration_s, limit=psd_segment_s, unit="s", source=source))
    elif psd_averages < PSD_MIN_AVERAGES:
        out.append(finding(
            "PSD_FEW_AVERAGES",
            f"{source}: PSD from {psd_averages} Welch average(s) (< {PSD_MIN_AVERAGES}): its peaks have a "
            f"random error of about +-{100 / math.sqrt(max(psd_averages, 1)):.0f} %",
            value=float(psd_averages), limit=float(PSD_MIN_AVERAGES), source=source))
    return out


#: Share of a_w or of VDV that the start transient of the record's mean may be before GRAVITY_MEAN warns,
#: and before it withholds the verdicts (the weighting starts at rest: a DC level is a step into it).
MEAN_TRANSIENT_WARN = 0.01
MEAN_TRANSIENT_INVALID = 0.05
#: Length of the unit-step response whose energy is the transient of a DC level [s]: the slowest corner of
#: any weighting (W_f's 0.08 Hz) has decayed by e^-30 long before.
_STEP_S = 60.0


@functools.lru_cache(maxsize=64)
def step_energies(w: Any, fs: float) -> tuple[float, float]:
    """(∫ s² dt [s], ∫ s⁴ dt [s]) of the weighting's response s to a unit step from rest at ``fs``: a DC
    level m adds m²·∫s² to the weighted record's ∫a_w² dt and m⁴·∫s⁴ to VDV⁴."""
    from compactor_ros.comfort.metrics import weight_signal

    s = weight_signal(np.ones(round(_STEP_S * fs)), fs, w)
    return float(np.sum(s * s) / fs), float(np.sum(s**4) / fs)


def mean_transient(mean: float, a_w: float, vdv: float, duration_s: float, w: Any, fs: float
                   ) -> tuple[float, float]:
    """The shares of ``a_w`` and ``vdv`` that the start transient m·s of a DC level m = ``mean`` accounts for
    (1.0 = all of it), estimated: a_w² = a_true² + m²∫s²/T and VDV⁴ = VDV_true⁴ + m⁴∫s⁴ + 6 m² a_true² ∫s²
    (the odd cross terms neglected: they vanish for a signal uncorrelated with the transient)."""
    e2, e4 = step_energies(w, float(fs))
    t2 = mean * mean * e2 / duration_s
    t4 = mean**4 * e4 + 6.0 * mean * mean * max(a_w * a_w - t2, 0.0) * e2
    share_a = 1.0 - math.sqrt(max(1.0 - t2 / a_w**2, 0.0)) if a_w > 0 else (1.0 if t2 > 0 else 0.0)
    share_v = 1.0 - max(1.0 - t4 / vdv**4, 0.0) ** 0.25 if vdv > 0 else (1.0 if t4 > 0 else 0.0)
    return share_a, share_v


def _pct(share: float) -> str:
    if share >= 0.99:
        return "nearly all"
    return f"{100 * share:.0f} %" if share >= 0.1 else f"{100 * share:.1f} %"


def mean_findings(mean: float, g: float, source: str = "seat", *, a_w: float = math.nan,
                  vdv: float = math.nan, duration_s: float = math.nan, weighting: Any = None,
                  fs: float = math.nan, invalidates: tuple[str, ...] | None = None) -> list[Any]:
    """The mean of a record said to be in m/s² with gravity removed: ≈ 1, or ≈ 1 − g (g subtracted from a
    record in g) → ACC_UNIT (invalid); a mean whose start transient is more than 1 % of a_w or VDV →
    GRAVITY_MEAN (invalid above 5 %; without a_w, vdv, weighting: |mean| > g/2). ``invalidates``: the
    verdicts an invalid finding withholds (default every one; the floor channel's: SEAT)."""
    for unit_mean, how in ((1.0, "that is a record in g with gravity included"),
                           (1.0 - g, f"that is a record in g with gravity included, from which g = {g:.4g} "
                                     "m/s² was subtracted: an IMU publishing g, not m/s²")):
        if abs(mean - unit_mean) <= G_UNIT_TOL:
            return [finding("ACC_UNIT",
                            f"{source}: mean {mean:.4g} m/s² with gravity removed: no vehicle seat averages "
                            f"{unit_mean:.3g} m/s² ({how}); convert to m/s² (REP-103) and remove gravity",
                            value=mean, unit="m/s²", source=source, invalidates=invalidates)]
    big = abs(mean) > 0.5 * g
    why = ("gravity still included, or removed twice (an IMU that already removed it, against REP-145)?"
           if big else "an offset sensor?")
    if abs(mean + 2.0 * g) <= 0.15 * g:  # -g read at rest, g subtracted (15 %: tilt and offset)
        why = ("the IMU reads -g at rest: mounted upside down, or its z axis points down (REP-103: z up); "
               "flip the sign of z")
    if weighting is None or not (math.isfinite(a_w) and duration_s > 0 and fs > 0):
        if not big:
            return []
        return [finding("GRAVITY_MEAN", f"{source}: mean {mean:.4g} m/s² (> g/2 = {0.5 * g:.4g}) after "
                        f"gravity handling: {why}", value=mean, limit=0.5 * g, unit="m/s²", source=source)]
    share_a, share_v = mean_transient(mean, a_w, vdv, duration_s, weighting, fs)
    share = max(share_a, share_v)
    if share <= MEAN_TRANSIENT_WARN:
        return []
    bad = share > MEAN_TRANSIENT_INVALID
    return [finding("GRAVITY_MEAN",
                    f"{source}: mean {mean:.4g} m/s² after gravity handling ({why}): the weighting starts at "
                    f"rest, so the offset is a step into it whose transient makes up about "
                    f"{_pct(share_a)} of a_w and {_pct(share_v)} of VDV"
                    + ("; no verdict (remove the offset)" if bad else ""),
                    severity="invalid" if bad else "warning",
                    invalidates=(EXPOSURE_VERDICTS if invalidates is None else invalidates) if bad else (),
                    value=share, limit=MEAN_TRANSIENT_INVALID if bad else MEAN_TRANSIENT_WARN, unit="",
                    source=source, mean=mean)]


class _Rail:
    """Runs of consecutive samples equal to the running maximum (of x; the minimum is the rail of −x)."""

    def __init__(self) -> None:
        self.value = -math.inf
        self._reset()

    def _reset(self) -> None:
        self.steps: list[float] = []   # entering step of each closed run
        self.lengths: list[int] = []
        self.runs = 0
        self.samples = 0
        self.open_len = 0              # a run still open at the end of the last block
        self.open_step = math.nan

    def _close(self, length: int, step: float) -> None:
        self.runs += 1
        self.samples += length
        if len(self.steps) < _MAX_RUNS_KEPT:
            self.steps.append(step)
            self.lengths.append(length)

    def add(self, x: np.ndarray, prev: float | None) -> None:
        bm = float(x.max())
        if bm > self.value:
            self.value = bm
            self._reset()
        if bm < self.value:
            if self.open_len:
                self._close(self.open_len, self.open_step)
                self.open_len = 0
            return
        eq = x == self.value
        d = np.diff(np.concatenate(([0], eq.view(np.int8), [0])))
        starts = np.flatnonzero(d == 1)
        ends = np.flatnonzero(d == -1)
        before = np.empty(starts.size)
        inner = starts > 0
        before[inner] = x[starts[inner] - 1]
        if starts.size and starts[0] == 0:
            before[0] = prev if prev is not None else math.nan
        steps = self.value - before
        lengths = (ends - starts).tolist()
        if starts.size and starts[0] == 0 and self.open_len:   # continues the run open at the last block
            lengths[0] += self.open_len
            steps[0] = self.open_step
        elif self.open_len:
            self._close(self.open_len, self.open_step)
        self.open_len = 0
        last_open = bool(ends.size) and ends[-1] == x.size
        for i, (ln, st) in enumerate(zip(lengths, steps.tolist(), strict=True)):
            if last_open and i == len(lengths) - 1:
                self.open_len, self.open_step = ln, st
            else:
                self._close(ln, st)

    def clipped(self, mean_step: float) -> tuple[int, int, int]:
        """(clip-like runs, samples on the rail, longest clip-like run) given the record's mean |Δx| (the
        open run included): once the rail is a clip, every sample on it is an overloaded one."""
        steps = np.asarray(self.steps + ([self.open_step] if self.open_len else []))
        lengths = np.asarray(self.lengths + ([self.open_len] if self.open_len else []), dtype=int)
        if steps.size == 0:
            return 0, 0, 0
        steep = np.nan_to_num(steps, nan=math.inf) >= CLIP_SLOPE_FACTOR * mean_step
        if self.runs + bool(self.open_len) > len(self.steps) + bool(self.open_len):  # more than kept
            steep[:] = True
        return int(steep.sum()), self.samples + self.open_len, int(lengths[steep].max(initial=0))


class ChannelChecker:
    """Saturation, dead-channel and stuck-value checks of one acceleration channel, fed in blocks.

    Parameters
    ----------
    fs
        Sample rate [Hz].
    source
        Name of the channel in the findings (``seat``, ``floor``, ``x``, a topic or column).
    invalidates
        Verdicts an invalid finding of this channel withholds (None: the codes' defaults; a floor channel
        passes ``("seat",)``: a dead floor voids SEAT, not the seat's own comfort class).
    """

    def __init__(self, fs: float, source: str = "seat", invalidates: tuple[str, ...] | None = None) -> None:
        self.fs = float(fs)
        self.source = source
        self.invalidates = invalidates
        self.n = 0
        self._x0 = 0.0                  # shift for the variance sums (no cancellation)
        self._s1 = 0.0
        self._s2 = 0.0
        self._sum_abs_step = 0.0
        self._prev: float | None = None
        self._hi = _Rail()
        self._lo = _Rail()
        self._stuck_min = max(STUCK_MIN_SAMPLES, math.ceil(STUCK_MIN_S * self.fs))
        self._run_val = math.nan        # the current run of identical values
        self._run_len = 0
        self.stuck: list[tuple[float, int]] = []   # (value, samples) of every stuck stretch
        self._stuck_total = 0

    def add(self, x: Any) -> None:
        """Add a block of samples [m/s²] (any length; the findings do not depend on how the record is cut)."""
        x = np.asarray(x, dtype=float).ravel()
        if x.size == 0:
            return
        if self.n == 0:
            self._x0 = float(x[0])
        y = x - self._x0
        self._s1 += float(y.sum())
        self._s2 += float(np.sum(y * y))  # not np.dot: BLAS threads spin on after it (a core per process)
        full = x if self._prev is None else np.concatenate(([self._prev], x))
        d = np.diff(full)
        self._sum_abs_step += float(np.abs(d).sum())
        self._hi.add(x, self._prev)
        self._lo.add(-x, None if self._prev is None else -self._prev)
        self._runs(x, d)
        self._prev = float(x[-1])
        self.n += x.size

    def _runs(self, x: np.ndarray, d: np.ndarray) -> None:
        """Stuck stretches: maximal runs of identical consecutive values, carried across blocks. ``d`` is
        the step into each sample of ``x`` (into x[1:] only when there is no previous sample)."""
        starts = np.flatnonzero(d != 0) + (1 if self._prev is None else 0)
        if self._prev is None:
            starts = np.concatenate(([0], starts))
        if starts.size == 0:               # the whole block continues the open run
            self._run_len += x.size
            return
        self._run_len += int(starts[0])     # samples before the first change continue the open run
        if self._run_len:
            self._end_run()
        lens = np.diff(starts)  # the runs closed inside the block; only the long ones are kept (_end_run)
        for i in np.flatnonzero(lens >= self._stuck_min).tolist():
            self._run_val, self._run_len = float(x[starts[i]]), int(lens[i])
            self._end_run()
        a = int(starts[-1])
        self._run_val, self._run_len = float(x[a]), x.size - a

    def _end_run(self) -> None:
        if self._run_len >= self._stuck_min:
            self.stuck.append((self._run_val, self._run_len))
            self._stuck_total += self._run_len
        self._run_len = 0

    def _stats(self) -> tuple[float, float]:
        mean = self._x0 + self._s1 / self.n
        var = max(self._s2 / self.n - (self._s1 / self.n) ** 2, 0.0)
        return mean, math.sqrt(var)

    def findings(self) -> list[Any]:
        """CHANNEL_DEAD, SATURATED and CHANNEL_STUCK findings of everything added so far."""
        if self.n < 2:
            return []
        kw: dict[str, Any] = {"source": self.source}
        if self.invalidates is not None:
            kw["invalidates"] = self.invalidates
        src, fs = self.source, self.fs
        mean, std = self._stats()
        if std < DEAD_STD:
            return [finding("CHANNEL_DEAD",
                            f"{src}: no signal: standard deviation {std:.3g} m/s² < {DEAD_STD:g} m/s² (below "
                            f"any accelerometer's noise floor) around {mean:.4g} m/s²: dead, disconnected "
                            "or constant channel; no verdict from it",
                            value=std, limit=DEAD_STD, unit="m/s²", **kw)]
        out = []
        mean_step = self._sum_abs_step / max(self.n - 1, 1)
        rails = []
        for name, rail, sign in (("upper", self._hi, 1.0), ("lower", self._lo, -1.0)):
            runs, samples, longest = rail.clipped(mean_step)
            if runs >= CLIP_MIN_RUNS or longest >= CLIP_LONG_RUN:
                rails.append((name, sign * rail.value, runs, samples))
        if rails:
            samples = sum(r[3] for r in rails)
            pct = 100.0 * samples / self.n
            where = " and ".join(f"{v:.4g} m/s² ({runs} runs)" for _, v, runs, _ in rails)
            out.append(finding("SATURATED",
                               f"{src}: saturated: {samples} samples ({pct:.2g} % of the record) sit on flat "
                               f"runs at the extreme {where}, entered steeply: an overloaded (clipped) "
                               "sensor; the peaks above the rail are lost, a_w, VDV and MTVV read low; "
                               "no verdict (ISO 8041-1: overload is indicated, not averaged)",
                               value=pct, limit=0.0, unit="%", clause="ISO 8041-1 overload indication",
                               rails_ms2=[v for _, v, _, _ in rails], **kw))
        rail_values = {r[1] for r in rails}
        stuck = [(v, n) for v, n in self.stuck + ([(self._run_val, self._run_len)]
                                                    if self._run_len >= self._stuck_min else [])
                 if v not in rail_values]
        if stuck:
            total = sum(n for _, n in stuck)
            frac = total / self.n
            longest = max(n for _, n in stuck)
            sev = "invalid" if frac > STUCK_INVALID_FRACTION else "warning"
            kw2 = dict(kw)
            if sev == "invalid" and self.invalidates is None:
                kw2["invalidates"] = (*EXPOSURE_VERDICTS, "seat")
            out.append(finding("CHANNEL_STUCK",
                               f"{src}: stuck: {len(stuck)} stretch(es) of identical values >= "
                               f"{self._stuck_min / fs:.3g} s, {100 * frac:.2g} % of the record (longest "
                               f"{longest / fs:.3g} s at {stuck[0][0]:.4g} m/s²)"
                               + ("; over 5 %: no verdict" if sev == "invalid" else ""),
                               severity=sev, value=100 * frac, limit=100 * STUCK_INVALID_FRACTION, unit="%",
                               **kw2))
        return out


def channel_findings(x: Any, fs: float, source: str = "seat",
                     invalidates: tuple[str, ...] | None = None) -> list[Any]:
    """:class:`ChannelChecker` of a whole record at once."""
    c = ChannelChecker(fs, source, invalidates)
    c.add(x)
    return c.findings()
