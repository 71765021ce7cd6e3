"""ISO 2631-1 clause 6 metrics: offline ``evaluate`` (FFT, exact analog weighting) and the result type.

The streaming path, ``ComfortAccumulator``, is in comfort/accumulator.py. Both paths reduce the signal to
the same running sums (Σa², Σa_w², Σa_w⁴, max|a_w|, MTVV, Welch PSD) and share one finishing step, so
``ComfortAccumulator.result()`` and ``evaluate()`` of the same samples differ only by the digital filter's
deviation from the analog response (< 1 % to 80 Hz at 1 kHz; docs/comfort.md, digital realisation).

Conventions (decided here, reported in every result):

- ``acc`` is the vertical seat acceleration without gravity [m/s²]. ``a_rms`` is the plain r.m.s. of the
  samples as given (paper eq. 23, r.m.s. of z̈_s): no mean is removed.
- The weighting filter starts from rest at the first sample (ISO 8041 test-signal practice); nothing is
  discarded unless the caller skips a warm-up.
- MTVV uses the running r.m.s. method of ``comfort.running_method`` (default linear, eq. 2) with
  τ = ``comfort.running_tau_s``; both MTVVs are reported.
- Excluded samples (``valid`` false, e.g. a sensor-fault interval): the weighting filter is fed the
  last valid input instead (0 before the first), so NaN never enters it and it does not restart; the
  samples are left out of every metric (a_w, VDV, crest peak, mean, r.m.s.), T counts valid samples only,
  the running r.m.s. window (MTVV) restarts after each excluded stretch, and no Welch segment straddles
  one. The result reports ``excluded_samples``, ``excluded_s`` and a warning.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from compactor_ros.comfort.checks import (
    channel_findings,
    duration_findings,
    level_findings,
    mean_findings,
    rate_findings,
)
from compactor_ros.comfort.dsp import exp_smooth, next_fast_len_real
from compactor_ros.comfort.psd import PsdResult, peak, peak_below, welch_runs
from compactor_ros.comfort.settings import ComfortSettings, comfort_settings
from compactor_ros.comfort.weightings import Weighting, weighting
from compactor_ros.errors import ConfigError
from compactor_ros.jsonutil import json_safe
from compactor_ros.validity import finding, gate, merge

__all__ = [
    "COMFORT_CLASSES",
    "COMFORT_CONVENTION",
    "VALIDITY_CRITERIA",
    "ComfortResult",
    "a8",
    "comfort_class",
    "evaluate",
    "running_rms",
    "validity",
    "weight_signal",
    "zone",
]

log = logging.getLogger(__name__)

# --- constants of the standard (not model numbers; cited to their clause) -------------------------------
#: Basic-method limit on the crest factor (ISO 2631-1 6.2.1).
CREST_LIMIT = 9.0
#: Additional methods are required above these ratios (ISO 2631-1 6.3.3, eqs. 6 and 7).
MTVV_RATIO_LIMIT = 1.5
VDV_RATIO_LIMIT = 1.75
#: The three criteria of the basic method's validity, in the order they are reported: (key of the value in
#: ``to_dict()``, the name printed, the limit, the clause). Exceeding any one makes the basic method (a_w
#: alone) insufficient; the additional methods (MTVV, VDV) are then to be reported (ISO 2631-1 6.2.1, 6.3.3).
VALIDITY_CRITERIA: tuple[tuple[str, str, float, str], ...] = (
    ("crest_factor", "crest factor", CREST_LIMIT, "ISO 2631-1 6.2.1"),
    ("mtvv_ratio", "MTVV/a_w", MTVV_RATIO_LIMIT, "ISO 2631-1 6.3.3 eq 6"),
    ("vdv_ratio", "VDV/(a_w·T^¼)", VDV_RATIO_LIMIT, "ISO 2631-1 6.3.3 eq 7"),
)
#: Reference duration of the daily exposure A(8) (ISO 2631-1 Annex B, EU 2002/44/EC) [s].
T0_S = 8.0 * 3600.0
#: k factors, seat surface (ISO 2631-1 7.2.3 health, 8.2.3 comfort): (x, y, z).
K_HEALTH = (1.4, 1.4, 1.0)
K_COMFORT = (1.0, 1.0, 1.0)
#: Horizontal seat channels use Wd (ISO 2631-1 Table 1).
HORIZONTAL_WEIGHTING = "Wd"
#: EU 2002/44/EC VDV action and limit values [m s^-1.75] (not carried in config/compactor.yaml).
EU_VDV_ACTION = 9.1
EU_VDV_LIMIT = 21.0
#: Annex C reactions, product convention: half-open classes [lower, upper) on the upper bounds of the
#: printed (overlapping) ranges (docs/comfort.md (comfort classes)) [m/s²].
COMFORT_CLASSES: tuple[tuple[float, str], ...] = (
    (0.315, "not uncomfortable"),
    (0.63, "a little uncomfortable"),
    (1.0, "fairly uncomfortable"),
    (1.6, "uncomfortable"),
    (2.5, "very uncomfortable"),
    (math.inf, "extremely uncomfortable"),
)
COMFORT_CONVENTION = (
    "ISO 2631-1 Annex C reactions on a_v; product convention: non-overlapping classes [lower, upper) "
    "at 0.315/0.63/1.0/1.6/2.5 m/s^2 (upper bounds of the printed overlapping ranges)"
)
HEALTH_ZONE_SOURCE = ("ISO 2631-1 Annex B health guidance caution zone (Fig. B.1, eq. B.1; "
                      "guidance, not a limit)")
EU_SOURCE = "EU 2002/44/EC exposure action/limit value (regulation, not ISO)"
#: Zero padding after the record for the FFT weighting: more than the filter memory (docs/comfort.md (digital
#: realisation)) [s].
MIN_PAD_S = 10.0


# --- building blocks ---------------------------------------------------------------------------------------
def comfort_class(a_v: float) -> str:
    """Annex C reaction for a vibration total value ``a_v`` [m/s²] (docs/comfort.md, comfort classes)."""
    if not math.isfinite(a_v):
        return "undefined"
    for upper, text in COMFORT_CLASSES:
        if a_v < upper:
            return text
    return COMFORT_CLASSES[-1][1]


def a8(a_w: float, exposure_hours: float, k: float = 1.0) -> float:
    """Daily exposure A(8) = k·a_w·√(T/T₀), T₀ = 8 h (ISO 2631-1 Annex B) [m/s²]."""
    return k * a_w * math.sqrt(exposure_hours * 3600.0 / T0_S)


def zone(value: float, lower: float, upper: float) -> str:
    """'below' | 'inside' | 'above' a closed guidance zone [lower, upper]."""
    if not math.isfinite(value):
        return "undefined"
    if value < lower:
        return "below"
    if value > upper:
        return "above"
    return "inside"


def validity(crest_factor: float, mtvv_ratio: float, vdv_ratio: float) -> dict[str, Any]:
    """Which of the basic method's validity criteria fired, in words that name them (VALIDITY_CRITERIA).

    Returns ``basic_method_adequate`` (no criterion exceeded; False when a ratio is undefined, a_w = 0),
    ``validity_exceeded`` (the fired criteria, e.g. ``["MTVV/a_w = 1.96 > 1.5 (ISO 2631-1 6.3.3 eq 6)"]``)
    and ``validity`` (one line for a report: the verdict, then every criterion with its value).
    """
    values = {"crest_factor": crest_factor, "mtvv_ratio": mtvv_ratio, "vdv_ratio": vdv_ratio}
    fired, within, undefined = [], [], []
    for key, name, limit, clause in VALIDITY_CRITERIA:
        v = values[key]
        if v is None or not math.isfinite(v):
            undefined.append(f"{name} undefined (a_w = 0)")
        elif v > limit:
            fired.append(f"{name} = {v:.3g} > {limit:g} ({clause})")
        else:
            within.append(f"{name} {v:.3g} <= {limit:g}")
    if fired:
        text = ("basic method (a_w alone) NOT sufficient: " + "; ".join(fired)
                + ": report MTVV and VDV" + (f" ({', '.join(within)})" if within else ""))
    elif undefined:
        text = "validity undefined: " + ", ".join(undefined)
    else:
        text = "basic method (a_w) adequate: " + ", ".join(within) + " (ISO 2631-1 6.2.1, 6.3.3)"
    return {"basic_method_adequate": not fired and not undefined, "validity_exceeded": fired,
            "validity": text}


def weight_signal(x: np.ndarray, fs: float, w: Weighting | str = "Wk") -> np.ndarray:
    """Frequency-weighted signal via the rFFT and the exact analog H(j2πf), filter started from rest.

    The record is zero-padded by more than the filter memory (≥ 10 s, ≥ 5 periods of the lowest corner)
    so the circular convolution equals the linear one (docs/comfort.md (digital realisation)).

    Parameters
    ----------
    x
        Acceleration [m/s²], uniform rate.
    fs
        Sample rate [Hz].
    w
        Weighting object or name.
    """
    w = weighting(w) if isinstance(w, str) else w
    x = np.asarray(x, dtype=float)
    corners = [c for c in (w.f1, w.f4, w.f5, w.f6) if math.isfinite(c)]
    pad_s = max(MIN_PAD_S, 5.0 / min(corners)) if corners else MIN_PAD_S
    n = next_fast_len_real(x.size + math.ceil(pad_s * fs))
    X = np.fft.rfft(x, n)
    return np.fft.irfft(X * _response(w, n, float(fs)), n)[: x.size]


@functools.lru_cache(maxsize=8)
def _response(w: Weighting, n: int, fs: float) -> np.ndarray:
    """H(j2πf) on the rFFT bins of ``n`` points at ``fs`` (read-only; the runs of a study share a length)."""
    h = w.response(np.fft.rfftfreq(n, 1.0 / fs))
    h.setflags(write=False)
    return h


def running_rms(aw: np.ndarray, fs: float, tau: float = 1.0, method: str = "linear") -> np.ndarray:
    """Running r.m.s. [m/s²] of a weighted signal (ISO 2631-1 6.3.1).

    ``linear`` (eq. 2): mean of a_w² over the last n_τ = round(τ·fs) samples (zeros before the start);
    ``exponential`` (eq. 3): I[n] = e^{−Δt/τ} I[n−1] + a_w²[n] Δt/τ, r.m.s. = √I.
    """
    sq = np.asarray(aw, dtype=float) ** 2
    dt = 1.0 / fs
    if method == "linear":
        ntau = max(1, round(tau * fs))
        c = np.cumsum(sq)
        s = c.copy()
        s[ntau:] -= c[:-ntau]
        return np.sqrt(np.maximum(s, 0.0) / ntau)
    if method == "exponential":
        alpha = math.exp(-dt / tau)
        return np.sqrt(exp_smooth(sq, dt / tau, alpha))
    raise ConfigError(f"comfort.running_method: unknown method {method!r} (linear | exponential)")


# --- result --------------------------------------------------------------------------------------------
@dataclass
class _Sums:
    """What both paths reduce a channel to."""

    n: int
    sum_a: float
    sum_a2: float
    sum_aw2: float
    sum_aw4: float
    max_abs_aw: float
    mtvv_linear: float
    mtvv_exponential: float


@dataclass
class ComfortResult:
    """ISO 2631-1 evaluation of one vertical seat record; ``to_dict()`` is the JSON form.

    Values in SI: accelerations [m/s²], VDV [m s^-1.75], PSD [m² s⁻³], frequencies [Hz], SEAT [%].
    Arrays (``weighted``, ``running``) are kept by :func:`evaluate` only (None from the accumulator).
    """

    samples: int
    fs_hz: float
    weighting: str
    a_mean: float
    a_rms: float
    a_w: float
    vdv: float
    mtvv: float
    mtvv_method: str
    mtvv_linear: float
    mtvv_exponential: float
    running_tau_s: float
    crest_factor: float
    psd: PsdResult
    low_band_hz: float
    exposure_hours: float
    zone_bounds: dict[str, float]
    eu_values: dict[str, float]
    filter_start: str = "rest"
    evaluation: str = "offline FFT, exact analog weighting"
    excluded_samples: int = 0
    excluded_s: float = 0.0
    warning: str | None = None
    floor_a_w: float | None = None
    floor_vdv: float | None = None
    a_wx: float | None = None
    a_wy: float | None = None
    weighted: np.ndarray | None = field(default=None, repr=False)
    running: np.ndarray | None = field(default=None, repr=False)
    #: What the checks found (compactor_ros.validity.Finding): in ``to_dict()`` as ``warnings``, and the
    #: verdicts an invalid finding withholds read ``not evaluated: CODE`` (docs/validity.md).
    findings: list[Any] = field(default_factory=list, repr=False)

    # --- derived -------------------------------------------------------------------------------------
    @property
    def duration_s(self) -> float:
        """Record length T = N/fs [s]."""
        return self.samples / self.fs_hz

    @property
    def mtvv_ratio(self) -> float:
        """MTVV / a_w (ISO 2631-1 eq. 6)."""
        return self.mtvv / self.a_w if self.a_w > 0 else math.nan

    @property
    def vdv_ratio(self) -> float:
        """VDV / (a_w·T^¼) (ISO 2631-1 eq. 7)."""
        return self.vdv / (self.a_w * self.duration_s**0.25) if self.a_w > 0 else math.nan

    @property
    def a_v(self) -> float:
        """Vibration total value for comfort (eq. 10, k = 1); a_v = a_wz for a vertical-only record."""
        return _total(K_COMFORT, self.a_wx, self.a_wy, self.a_w)

    @property
    def a_v_health(self) -> float:
        """Vibration total value with the health k factors 1.4, 1.4, 1.0 (eq. 10)."""
        return _total(K_HEALTH, self.a_wx, self.a_wy, self.a_w)

    @property
    def a8(self) -> float:
        """A(8) of the dominant axis, max(1.4·a_wx, 1.4·a_wy, a_wz)·√(T_exp/8 h) (Annex B; EU 2002/44/EC)."""
        kx, ky, kz = K_HEALTH
        dom = max(kx * (self.a_wx or 0.0), ky * (self.a_wy or 0.0), kz * self.a_w)
        return a8(dom, self.exposure_hours)

    @property
    def vdv_exposure(self) -> float:
        """VDV of the daily exposure, VDV·(T_exp/T)^¼ (eq. B.2 scaling) [m s^-1.75]."""
        return self.vdv * (self.exposure_hours * 3600.0 / self.duration_s) ** 0.25

    @property
    def seat_value(self) -> float | None:
        """SEAT = a_w,seat / a_w,floor [%] (ISO 10326-1; docs/comfort.md), None without a floor signal."""
        if self.floor_a_w is None:
            return None
        return 100.0 * self.a_w / self.floor_a_w if self.floor_a_w > 0 else math.nan

    @property
    def seat_vdv_value(self) -> float | None:
        """SEAT on VDV = VDV_seat / VDV_floor [%] (for shock-laden records), None without a floor signal."""
        if self.floor_vdv is None:
            return None
        return 100.0 * self.vdv / self.floor_vdv if self.floor_vdv > 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (NaN becomes None). SEAT is in percent (``seat_value``, ``seat_vdv_value``);
        ``seat_ratio`` is the same SEAT as a plain ratio (a_w,seat / a_w,floor)."""
        f_pk, g_pk = peak(self.psd.f, self.psd.G)
        f_lo, g_lo = peak_below(self.psd.f, self.psd.G, self.low_band_hz)
        zb = self.zone_bounds
        crest = self.crest_factor
        d: dict[str, Any] = {
            "samples": self.samples,
            "duration_s": self.duration_s,
            "fs_hz": self.fs_hz,
            "weighting": self.weighting,
            "filter_start": self.filter_start,
            "evaluation": self.evaluation,
            "excluded_samples": int(self.excluded_samples),
            "excluded_s": self.excluded_s,
            "warning": self.warning,
            "a_mean": self.a_mean,
            "a_rms": self.a_rms,
            "a_rms_note": "plain r.m.s. of the samples as given (paper eq 23), gravity excluded, mean kept",
            "a_w": self.a_w,
            "vdv": self.vdv,
            "evdv": 1.4 * self.a_w * self.duration_s**0.25,
            "mtvv": self.mtvv,
            "mtvv_method": f"{self.mtvv_method} running r.m.s., tau = {self.running_tau_s:g} s",
            "mtvv_linear": self.mtvv_linear,
            "mtvv_exponential": self.mtvv_exponential,
            "crest_factor": crest,
            "mtvv_ratio": self.mtvv_ratio,
            "vdv_ratio": self.vdv_ratio,
            "crest_factor_exceeds_9": bool(crest > CREST_LIMIT),
            "mtvv_ratio_exceeds_1_5": bool(self.mtvv_ratio > MTVV_RATIO_LIMIT),
            "vdv_ratio_exceeds_1_75": bool(self.vdv_ratio > VDV_RATIO_LIMIT),
            **validity(crest, self.mtvv_ratio, self.vdv_ratio),
            "psd_peak_hz": f_pk,
            "psd_peak": g_pk,
            "psd_peak_below_4hz_hz": f_lo,
            "psd_peak_below_4hz": g_lo,
            "psd_low_band_hz": self.low_band_hz,
            "psd": self.psd.describe(),
            "a_v": self.a_v,
            "comfort": comfort_class(self.a_v),
            "comfort_convention": COMFORT_CONVENTION,
            "exposure_hours": self.exposure_hours,
            "a8": self.a8,
            "health_zone": zone(self.a8, zb["lower"], zb["upper"]),
            "health_zone_bounds": [zb["lower"], zb["upper"]],
            "vdv_exposure": self.vdv_exposure,
            "vdv_zone": zone(self.vdv_exposure, zb["vdv_lower"], zb["vdv_upper"]),
            "vdv_zone_bounds": [zb["vdv_lower"], zb["vdv_upper"]],
            "health_zone_source": HEALTH_ZONE_SOURCE,
            "eu_action_exceeded": bool(self.a8 > self.eu_values["action"]),
            "eu_limit_exceeded": bool(self.a8 > self.eu_values["limit"]),
            "eu_vdv_action_exceeded": bool(self.vdv_exposure > EU_VDV_ACTION),
            "eu_vdv_limit_exceeded": bool(self.vdv_exposure > EU_VDV_LIMIT),
            "eu_values": {"a8_action": self.eu_values["action"], "a8_limit": self.eu_values["limit"],
                          "vdv_action": EU_VDV_ACTION, "vdv_limit": EU_VDV_LIMIT},
            "eu_source": EU_SOURCE,
            "seat_value": self.seat_value,
            "seat_value_unit": "%",
            "seat_ratio": None if self.seat_value is None else self.seat_value / 100.0,
            "floor_a_w": self.floor_a_w,
            "floor_vdv": self.floor_vdv,
            "seat_vdv_value": self.seat_vdv_value,
        }
        if self.a_wx is not None or self.a_wy is not None:
            d.update({"a_wx": self.a_wx, "a_wy": self.a_wy, "a_v_health": self.a_v_health,
                      "k_comfort": list(K_COMFORT), "k_health": list(K_HEALTH)})
        return json_safe(gate(d, self.findings))


def _total(k: tuple[float, float, float], ax: float | None, ay: float | None, az: float) -> float:
    # vibration total value, ISO 2631-1 eq. 10
    return math.sqrt((k[0] * (ax or 0.0)) ** 2 + (k[1] * (ay or 0.0)) ** 2 + (k[2] * az) ** 2)


def _finish(c: ComfortSettings, fs: float, w: Weighting, s: _Sums, psd: PsdResult,
            exposure_hours: float | None, floor: _Sums | None = None, *, findings: Sequence[Any] = (),
            **extra: Any) -> ComfortResult:
    """The one finishing step of both paths: the metrics from the running sums, and the findings
    (``findings``: the rate and channel checks of the caller; here: the mean, the record length, the
    excluded samples; docs/validity.md)."""
    dt = 1.0 / fs
    T = s.n * dt
    a_w = math.sqrt(s.sum_aw2 * dt / T)          # eq. 1
    vdv = (s.sum_aw4 * dt) ** 0.25               # eq. 5
    method = c.running_method
    mtvv = s.mtvv_linear if method == "linear" else s.mtvv_exponential  # eq. 4
    floor_a_w = floor_vdv = None
    if floor is not None:
        floor_a_w = math.sqrt(floor.sum_aw2 * dt / T)
        floor_vdv = (floor.sum_aw4 * dt) ** 0.25
    hours = c.check_exposure_hours(c.exposure_hours if exposure_hours is None else exposure_hours)
    found = list(findings)
    found += mean_findings(s.sum_a / s.n, c.gravity, a_w=a_w, vdv=vdv, duration_s=T, weighting=w, fs=fs)
    if floor is not None:  # the floor's offset inflates the floor a_w, and SEAT with it
        found += mean_findings(floor.sum_a / floor.n, c.gravity, "floor", a_w=floor_a_w, vdv=floor_vdv,
                               duration_s=T, weighting=w, fs=fs, invalidates=("seat",))
    found += duration_findings(T, c.running_tau_s, c.psd_segment_s, psd.averages, psd.df)
    found += level_findings(a_w)
    if extra.get("excluded_samples"):
        found.append(finding("EXCLUDED_SAMPLES", str(extra["warning"]), value=extra["excluded_s"], unit="s",
                             source="seat"))
    return ComfortResult(
        samples=s.n,
        fs_hz=float(fs),
        weighting=w.name,
        a_mean=s.sum_a / s.n,
        a_rms=math.sqrt(s.sum_a2 / s.n),         # paper eq. 23
        a_w=a_w,
        vdv=vdv,
        mtvv=mtvv,
        mtvv_method=method,
        mtvv_linear=s.mtvv_linear,
        mtvv_exponential=s.mtvv_exponential,
        running_tau_s=c.running_tau_s,
        crest_factor=s.max_abs_aw / a_w if a_w > 0 else math.nan,
        psd=psd,
        low_band_hz=c.low_band_hz,
        exposure_hours=hours,
        zone_bounds={"lower": c.health_zone_lower, "upper": c.health_zone_upper,
                     "vdv_lower": c.vdv_zone_lower, "vdv_upper": c.vdv_zone_upper},
        eu_values={"action": c.eu_action, "limit": c.eu_limit},
        floor_a_w=floor_a_w,
        floor_vdv=floor_vdv,
        findings=merge(found),
        **extra,
    )


def _check_signal(x: Any, name: str, n: int | None = None) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ConfigError(f"{name}: expected a 1-D array, got shape {a.shape}")
    if a.size < 2:
        raise ConfigError(f"{name}: need at least 2 samples, got {a.size}")
    if n is not None and a.size != n:
        raise ConfigError(f"{name}: {a.size} samples, but the seat signal has {n}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: contains NaN or infinite values")
    return a


def _exclusion(n_excluded: int, fs: float, n_valid: int) -> dict[str, Any]:
    """Result fields and the warning for ``n_excluded`` left-out samples."""
    if n_excluded <= 0:
        return {}
    msg = (f"{n_excluded} samples ({n_excluded / fs:g} s) excluded from the metrics (invalid/faulty "
           f"interval); T = {n_valid / fs:g} s counts valid samples only")
    log.warning(msg)
    return {"excluded_samples": int(n_excluded), "excluded_s": n_excluded / fs, "warning": msg}


def _valid_mask(valid: Any, n: int) -> np.ndarray | None:
    if valid is None:
        return None
    m = np.asarray(valid)
    if m.ndim == 0:
        return None if bool(m) else np.zeros(n, bool)
    if m.ndim != 1 or m.size != n:
        raise ConfigError(f"valid mask: {m.size} values of shape {m.shape}, but the seat signal has {n}")
    return m.astype(bool)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True in ``mask``."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _hold(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``x`` with each invalid sample replaced by the last valid one (0 before the first)."""
    idx = np.where(mask, np.arange(x.size), -1)
    np.maximum.accumulate(idx, out=idx)
    return np.where(idx >= 0, x[np.maximum(idx, 0)], 0.0)


def _masked_signal(x: Any, name: str, n: int | None, mask: np.ndarray | None) -> np.ndarray:
    """Checked signal; with a mask only the valid samples must be finite, the rest is held."""
    if mask is None:
        return _check_signal(x, name, n)
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ConfigError(f"{name}: expected a 1-D array, got shape {a.shape}")
    if n is not None and a.size != n:
        raise ConfigError(f"{name}: {a.size} samples, but the seat signal has {n}")
    if not np.all(np.isfinite(a[mask])):
        raise ConfigError(f"{name}: contains NaN or infinite values in valid samples")
    return _hold(a, mask)


def _offline_sums(x: np.ndarray, aw: np.ndarray, lin: np.ndarray, ex: np.ndarray) -> _Sums:
    aw2 = aw * aw
    s = _Sums(
        n=int(x.size),
        sum_a=float(np.sum(x)),
        sum_a2=float(np.sum(x * x)),
        sum_aw2=float(np.sum(aw2)),
        sum_aw4=float(np.sum(aw2 * aw2)),
        max_abs_aw=float(np.max(np.abs(aw))),   # crest factor on |a_w| (docs/comfort.md (metrics))
        mtvv_linear=float(np.max(lin)),
        mtvv_exponential=float(np.max(ex)),
    )
    return s


# --- offline -------------------------------------------------------------------------------------------
def _selection(n: int, mask: np.ndarray | None, settle_s: float, fs: float) -> tuple[int, np.ndarray]:
    """Samples that count: valid and after the first ``settle_s`` [s]; returns (settle samples, selection)."""
    n0 = round(settle_s * fs) if settle_s > 0 else 0
    if not 0 <= n0 <= n - 2:
        raise ConfigError(f"settle time {settle_s!r} s leaves fewer than 2 of {n} samples")
    sel = np.ones(n, bool) if mask is None else mask.copy()
    sel[:n0] = False
    if int(sel.sum()) < 2:
        raise ConfigError(f"need at least 2 valid samples to evaluate, got {int(sel.sum())}")
    return n0, sel


def _running_both(aw: np.ndarray, fs: float, tau: float, mask: np.ndarray | None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Linear and exponential running r.m.s. (eqs. 2, 3), restarted after each excluded stretch."""
    lin = np.zeros(aw.size)
    ex = np.zeros(aw.size)
    for r0, r1 in _runs(np.ones(aw.size, bool) if mask is None else mask):
        lin[r0:r1] = running_rms(aw[r0:r1], fs, tau, "linear")
        ex[r0:r1] = running_rms(aw[r0:r1], fs, tau, "exponential")
    return lin, ex


def _horizontal(x: Any, y: Any, fs: float, mask: np.ndarray | None, sel: np.ndarray
                ) -> tuple[dict[str, float], list[Any]]:
    """Wd-weighted r.m.s. a_wx, a_wy [m/s²] of the horizontal channels given (for a_v, eq. 10), and the
    channel checks of each (a bad horizontal channel withholds the verdicts a_v and A(8) decide)."""
    wd = weighting(HORIZONTAL_WEIGHTING)
    out, found = {}, []
    for name, ch in (("a_wx", x), ("a_wy", y)):
        if ch is not None:
            axis = name[-1]
            raw = _masked_signal(ch, f"{axis} acceleration", sel.size, mask)
            found += channel_findings(raw[sel], fs, axis, invalidates=("comfort", "health", "eu"))
            # a tilted seat puts g·sin(tilt) on x or y: a constant W_d removes in the steady state but whose
            # step into the filter (started at rest) would stay in a_w and VDV; removed here as the mean
            h = weight_signal(raw - float(np.mean(raw[sel])), fs, wd)[sel]
            out[name] = float(np.sqrt(np.mean(h * h)))
    return out, found


def evaluate(
    acc: Sequence[float] | np.ndarray,
    fs: float,
    *,
    floor: Sequence[float] | np.ndarray | None = None,
    x: Sequence[float] | np.ndarray | None = None,
    y: Sequence[float] | np.ndarray | None = None,
    cfg: Any = None,
    exposure_hours: float | None = None,
    settle_s: float = 0.0,
    valid: Sequence[bool] | np.ndarray | None = None,
) -> ComfortResult:
    """Evaluate a vertical seat acceleration record by ISO 2631-1 (offline, exact analog weighting).

    Parameters
    ----------
    acc
        Vertical seat acceleration without gravity [m/s²], uniform rate ``fs``.
    fs
        Sample rate [Hz].
    floor
        Cab-floor vertical acceleration at the seat base [m/s²], same samples: gives the SEAT value.
    x, y
        Horizontal seat accelerations [m/s²] (Wd); give the vibration total value a_v (eq. 10).
    cfg
        The evaluation settings: a :class:`~compactor_ros.comfort.settings.ComfortSettings`, or a
        :class:`compactor_ros.config.Config` (its ``comfort`` section and ``gravity``); None uses the
        standard defaults of ``ComfortSettings()``.
    exposure_hours
        Daily exposure for A(8) [h]; None uses ``comfort.exposure_hours``.
    settle_s
        0 (default): the filter starts from rest at the first sample and every sample counts. > 0: the
        weighting filter runs over the first ``settle_s`` [s] but those samples are left out of every
        metric and the PSD (evaluation "from steady state", docs/comfort.md (digital realisation)).
    valid
        Boolean mask, one per sample (None: all valid). Invalid samples (may be NaN) are excluded: the
        filter is fed the last valid input, the metrics and the PSD use valid samples only, T = valid
        samples/fs, the running r.m.s. restarts after each excluded stretch (module docstring).

    Returns
    -------
    ComfortResult
        All clause-6 quantities, PSD, A(8) with the guidance zone, comfort class, SEAT.
    """
    c = comfort_settings(cfg)
    if not fs > 0 or not math.isfinite(fs):
        raise ConfigError(f"sample rate must be a positive number [Hz], got {fs!r}")
    n_all = int(np.asarray(acc).size) if np.asarray(acc).ndim == 1 else None
    mask = _valid_mask(valid, n_all) if n_all is not None else None
    a = _masked_signal(acc, "seat acceleration", None, mask)
    n0, sel = _selection(a.size, mask, settle_s, fs)
    w = weighting(c.weighting)
    found = rate_findings(fs, w)          # refused below what the weighting needs (ValidityError)
    found += channel_findings(a[sel], fs, "seat")
    aw_all = weight_signal(a, fs, w)   # held input over excluded stretches: the filter never restarts
    lin, ex = _running_both(aw_all, fs, c.running_tau_s, mask)
    lin, ex = lin[sel], ex[sel]
    aw = aw_all[sel]
    sums = _offline_sums(a[sel], aw, lin, ex)
    psd = welch_runs(a, fs, _runs(sel), segment_s=c.psd_segment_s, overlap=c.psd_overlap)
    floor_sums = None
    if floor is not None:
        fa = _masked_signal(floor, "floor acceleration", aw_all.size, mask)
        found += channel_findings(fa[sel], fs, "floor", invalidates=("seat",))
        fw = weight_signal(fa, fs, w)[sel]
        floor_sums = _Sums(fw.size, float(np.sum(fa[sel])), 0.0, float(np.sum(fw**2)), float(np.sum(fw**4)),
                           0.0, 0.0, 0.0)
    extra: dict[str, Any] = {}
    if n0:
        extra["filter_start"] = f"steady state: filter ran over the first {n0 / fs:g} s, excluded"
    horizontal, h_found = _horizontal(x, y, fs, mask, sel)
    extra.update(horizontal)
    found += h_found
    if mask is not None:
        extra.update(_exclusion(int(a.size - mask.sum()), fs, int(sel.sum())))
    res = _finish(c, fs, w, sums, psd, exposure_hours, floor_sums, findings=found, **extra)
    res.weighted = aw
    res.running = lin if res.mtvv_method == "linear" else ex
    return res
