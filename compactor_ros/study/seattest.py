"""The ISO 7096 laboratory seat test on the simulated rig: SEAT under a class input, and the damping test.

What the test does (docs/seattest.md; the clause numbers are ISO 7096's as its published tables of contents
give them, the procedure as far as sources were found):

* **SEAT test** (ISO 7096 5.5.1, ISO 10326-1): the seat on the rig (``rig.kind`` samples) is driven by the
  platform acceleration of an input spectral class (:mod:`compactor_ros.model.seat_input`), one seeded
  realisation per repeat; for each test person (a seat + driver mass) the SEAT factor is
  ``mean_r a_w,seat / mean_r a_w,floor`` over the repeats (W_k, ISO 2631-1), the mean over three trials
  per person as ISO 10326-1 asks. The recorded interval is one period of the synthesised multisine (the
  warm-up is its periodic continuation), so its r.m.s. and its spectrum are the target's exactly; the input
  check compares them in one-third-octave bands across the class band (:func:`input_check`).
* **Damping test** (ISO 7096 5.5.2): sine dwells of constant platform displacement on a logarithmic grid of
  frequencies, refined around the largest seat/platform acceleration ratio; the ratio of the fundamental
  amplitudes at the resonance is the seat's transmissibility there. The input of the standard's damping
  test (its amplitude and band) was not found: the displacement amplitude and the grid are this product's
  choice (:data:`DAMPING`), given in every report. ISO 7096:2020 has a separate damping test for active and
  semi-active suspensions (5.5.3); its procedure was not found either, so controlled seats get the same test,
  and the report says so.
* **Verdicts**: SEAT ≤ the class's SEAT limit for every test person, transmissibility at resonance ≤ the
  damping limit. ISO 7096's limits were not found in the stored sources: they come from the user (a YAML,
  :func:`load_class_file`, or ``--seat-limit`` / ``--damping-limit``); without them the verdict is
  ``not evaluated: TEST_LIMIT_MISSING``. A run on the end-stops withholds the verdict of its test
  (END_STOP_CONTACT, invalid here: the stop is an estimated rubber law), as does an input outside its
  tolerance (RIG_INPUT_TOLERANCE).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from compactor_ros.errors import ConfigError
from compactor_ros.model.seat_input import CLASSES, InputClass, band_gain2, synthesize
from compactor_ros.validity import Finding, finding, merge, not_evaluated, withheld

__all__ = ["DAMPING", "DEFAULTS", "Limits", "damping_test", "generate_input", "input_check",
           "load_class_file", "resolve_class", "run_seat_test", "seat_runs", "third_octave_bands"]

#: Test settings that are this product's choices, not the standard's (docs/seattest.md says which were found):
#: recorded duration per run [s], warm-up [s], repeats per test person (ISO 10326-1: three trials, the SEAT
#: from their mean a_w).
DEFAULTS = {"duration_s": 120.0, "warmup_s": 10.0, "repeats": 3, "seed": 0}
#: Damping test (product choice; the standard's input was not found): platform displacement amplitude [m],
#: grid [Hz] and points, refinement points, dwell warm-up (periods and at least seconds) and recorded periods.
DAMPING = {"amplitude_m": 0.01, "f_lo_hz": 0.2, "f_hi_hz": 10.0, "points": 40, "refine": 12,
           "warm_periods": 20, "warm_min_s": 20.0, "record_periods": 10}
#: Input check: the r.m.s. in the class band within this fraction of the target [-].
RMS_TOLERANCE = 0.02


@dataclass(frozen=True)
class Limits:
    """Acceptance limits of one class: SEAT factor (ratio, ≤) and transmissibility at resonance (≤)."""

    seat: float | None = None
    damping: float | None = None
    source: str | None = None


#: Largest plausible limit of each kind: a SEAT factor is a ratio (0.9 = 90 %) and no seat standard accepts
#: a seat that multiplies the platform's weighted vibration threefold; a transmissibility at resonance above
#: 10 is an undamped seat. A larger number is most likely a percentage.
LIMIT_MAX = {"seat": 3.0, "damping": 10.0}


def check_limit(value: float | None, kind: str, where: str) -> None:
    """A limit that cannot be a ratio (e.g. 90 meant as 90 %) is refused with the ratio it likely means."""
    if value is not None and value > LIMIT_MAX[kind]:
        what = "a SEAT limit" if kind == "seat" else "a limit of the transmissibility at resonance"
        raise ConfigError(f"{where}: {value:g} cannot be {what}, a ratio (0.9 = 90 %; at most "
                          f"{LIMIT_MAX[kind]:g}): a percentage? give {value / 100:g} for {value:g} %")


# --- classes and limits -------------------------------------------------------------------------------------

def _float(v: Any, what: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ConfigError(f"{what}: {v!r} is not a number") from None
    if not math.isfinite(x):
        raise ConfigError(f"{what}: must be finite, got {v!r}")
    return x


def _pair(v: Any, what: str) -> tuple[float, float]:
    if not (isinstance(v, (list, tuple)) and len(v) == 2):
        raise ConfigError(f"{what}: expected [a, b], got {v!r}")
    return _float(v[0], what), _float(v[1], what)


def load_class_file(path: str | Path) -> tuple[dict[str, InputClass], dict[str, Limits]]:
    """Classes and limits from a user's YAML (docs/seattest.md)::

        source: "ISO 7096:2020 Table 3 (my copy)"     # cited in every report
        classes:
          EM5: {seat_limit: 1.0, damping_limit: 1.5}  # limits for a built-in class
          SOIL:                                       # a class of one's own
            highpass: [4, 1.5]                        # Butterworth order, corner [Hz]
            lowpass: [2, 3.0]
            a_rms: 1.2                                # [m/s^2] in band_hz
            band_hz: [0.89, 17.78]
            psd: [[0.5, 0.01], [2.0, 1.0], [20, 0.001]]   # or a table [f Hz, G (m/s^2)^2/Hz]
            seat_limit: 0.9
            damping_limit: 2.0

    Raises ConfigError naming the file and the key for anything malformed.
    """
    import yaml

    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except FileNotFoundError:
        raise ConfigError(f"--classes {p}: file not found") from None
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"--classes {p}: cannot read ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict) or not isinstance(data.get("classes"), dict):
        raise ConfigError(f"--classes {p}: expected a mapping with 'classes: {{NAME: {{...}}}}'")
    src = str(data.get("source") or f"user file {p}")
    classes: dict[str, InputClass] = {}
    limits: dict[str, Limits] = {}
    known = {"highpass", "lowpass", "a_rms", "band_hz", "psd", "tolerance", "seat_limit", "damping_limit",
             "source"}
    for name, d in data["classes"].items():
        name = str(name).upper()
        w = f"--classes {p}: {name}"
        if not isinstance(d, dict):
            raise ConfigError(f"{w}: expected a mapping")
        bad = sorted(set(d) - known)
        if bad:
            raise ConfigError(f"{w}: unknown key {bad[0]!r} (known: {', '.join(sorted(known))})")
        csrc = str(d.get("source") or src)
        seat = _float(d["seat_limit"], f"{w}: seat_limit") if d.get("seat_limit") is not None else None
        damp = (_float(d["damping_limit"], f"{w}: damping_limit") if d.get("damping_limit") is not None
                else None)
        for key, v in (("seat_limit", seat), ("damping_limit", damp)):
            if v is not None and not v > 0:
                raise ConfigError(f"{w}: {key} must be > 0, got {v}")
            check_limit(v, key.split("_")[0], f"{w}: {key}")
        limits[name] = Limits(seat, damp, csrc)
        shape = {k: d[k] for k in ("highpass", "lowpass", "psd", "a_rms", "band_hz") if k in d}
        if not shape:
            if name not in CLASSES:
                raise ConfigError(f"{w}: not a built-in class ({', '.join(CLASSES)}): give its highpass, "
                                  "lowpass, a_rms and band_hz, or a psd table")
            continue
        if "band_hz" not in d:
            raise ConfigError(f"{w}: band_hz [f_lo, f_hi] is needed")
        table = None
        if "psd" in d:
            try:
                table = tuple((float(a), float(b)) for a, b in d["psd"])
            except (TypeError, ValueError):
                raise ConfigError(f"{w}: psd must be a list of [f, G] pairs") from None
        hp = lp = None
        if table is None:
            for key in ("highpass", "lowpass"):
                if key not in d:
                    raise ConfigError(f"{w}: {key} [order, corner Hz] is needed (or a psd table)")
            n_h, f_h = _pair(d["highpass"], f"{w}: highpass")
            n_l, f_l = _pair(d["lowpass"], f"{w}: lowpass")
            hp, lp = (int(n_h), f_h), (int(n_l), f_l)
        classes[name] = InputClass(
            name, hp, lp, _float(d["a_rms"], f"{w}: a_rms") if d.get("a_rms") is not None else None,
            _pair(d["band_hz"], f"{w}: band_hz"), source=csrc, table=table,
            **({"tolerance": _float(d["tolerance"], f"{w}: tolerance")} if "tolerance" in d else {}))
    return classes, limits


def resolve_class(name: str, user: dict[str, InputClass] | None = None) -> InputClass:
    """A class by name: the user's file first, then the built-in EM1-EM9; ConfigError naming the choices."""
    key = str(name).upper().replace(" ", "")
    if user and key in user:
        return user[key]
    if key in CLASSES:
        return CLASSES[key]
    have = sorted({*CLASSES, *(user or {})})
    raise ConfigError(f"--class {name}: unknown input class (have {', '.join(have)}; others from --classes "
                      "FILE)")


# --- input --------------------------------------------------------------------------------------------------

def generate_input(cls: InputClass, n_warm: int, n_rec: int, n_extra: int, fs: float, seed: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Platform acceleration on the exchange grid for a run of ``n_warm`` + ``n_rec`` (+ ``n_extra``)
    samples: one period of ``n_rec`` samples (:func:`~compactor_ros.model.seat_input.synthesize`) and its
    periodic continuation over the warm-up and the tail, so that the recorded interval is exactly that
    period. Returns (t [s], a [m/s²])."""
    period = synthesize(cls, int(n_rec), fs, seed)
    k = np.arange(int(n_warm) + int(n_rec) + int(n_extra))
    a = period[(k - int(n_warm)) % int(n_rec)]
    return k / fs, a


def third_octave_bands(f_lo: float, f_hi: float) -> list[tuple[float, float, float]]:
    """(lower, centre, upper) [Hz] of the base-10 one-third-octave bands (IEC 61260) whose centres lie in
    [f_lo, f_hi]."""
    out = []
    for i in range(-30, 31):
        fc = 10.0 ** (i / 10.0)
        if f_lo <= fc <= f_hi:
            out.append((fc * 10.0 ** (-0.05), fc, fc * 10.0 ** 0.05))
    return out


def input_check(a: np.ndarray, fs: float, cls: InputClass) -> dict[str, Any]:
    """The platform acceleration of a run against its class: r.m.s. through the class band-pass, and the mean
    PSD in each one-third-octave band of the class band (periodogram of the record, which is one period of
    the synthesised input) against the target's mean there, as a fraction of the target's maximum.

    Returns ``rms``, ``rms_target``, ``rms_error_pct``, ``bands`` (centre, measured, target), ``max_dev``
    (fraction of the target peak), ``tolerance``, ``within``.
    """
    a = np.asarray(a, dtype=float) - float(np.mean(a))
    n = a.size
    spec = np.fft.rfft(a)
    f = np.fft.rfftfreq(n, 1.0 / fs)
    df = fs / n
    G = 2.0 * np.abs(spec) ** 2 / (n * fs)  # one-sided periodogram [(m/s²)²/Hz]
    G[0] *= 0.5
    lo, hi = cls.band_hz
    rms = math.sqrt(float(np.sum(G * band_gain2(f, lo, hi)) * df))
    target_rms = cls.band_rms
    tgt = cls.psd(f)
    peak = float(np.max(cls.psd(np.geomspace(lo, hi, 2001))))
    bands = []
    max_dev = 0.0
    for b_lo, fc, b_hi in third_octave_bands(lo, hi):
        m = (f >= b_lo) & (f < b_hi)
        if not np.any(m):
            continue
        g_m, g_t = float(np.mean(G[m])), float(np.mean(tgt[m]))
        bands.append({"f_hz": fc, "measured": g_m, "target": g_t})
        max_dev = max(max_dev, abs(g_m - g_t) / peak)
    err = 100.0 * (rms / target_rms - 1.0)
    return {"rms": rms, "rms_target": target_rms, "rms_error_pct": err, "bands": bands, "max_dev": max_dev,
            "tolerance": cls.tolerance, "rms_tolerance_pct": 100.0 * RMS_TOLERANCE,
            "within": bool(max_dev <= cls.tolerance and abs(err) <= 100.0 * RMS_TOLERANCE)}


# --- the SEAT runs ------------------------------------------------------------------------------------------

def _rig_cfg(cfg: Any, mass: float, duration_s: float, warmup_s: float, extra: dict[str, Any] | None = None
             ) -> Any:
    ov = {"rig.kind": "samples", "seat.mass": float(mass), "run.duration_s": float(duration_s),
          "run.warmup_s": float(warmup_s)}
    ov.update(extra or {})
    return cfg.with_overrides(ov)


def _end_stop_findings(res: Any, test: str, verdict: str, where: str) -> list[Finding]:
    """The run's own checks (sim/checks.py); END_STOP_CONTACT made invalid for this test's verdict."""
    out = []
    for f in res.findings():
        if f.code == "END_STOP_CONTACT":
            f = replace(f, severity="invalid", invalidates=(verdict,),
                        message=f"{test}, {where}: {f.message}")
        else:
            f = replace(f, message=f"{test}, {where}: {f.message}")
        out.append(f)
    return out


def seat_runs(cfg: Any, cls: InputClass, masses: Sequence[float], *, repeats: int, duration_s: float,
              warmup_s: float, seed: int, keep_arrays: bool = False) -> dict[str, Any]:
    """The SEAT runs: every test person × repeat on the class input; per person the SEAT factor.

    Repeat r uses the input realisation ``seed + r`` for every person (a laboratory replays one drive
    signal per trial). Returns ``runs`` (per run: mass, repeat, seed, a_w seat/floor, SEAT, end-stop hits,
    input check), ``persons`` (SEAT of the mean a_w, its spread over the repeats), ``findings`` and, with
    ``keep_arrays``, the first run's signals for the figure.
    """
    from compactor_ros.comfort import evaluate, welch_psd
    from compactor_ros.model.plant import Plant
    from compactor_ros.sim import simulate

    if repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {repeats}")
    runs, persons, found = [], [], []
    arrays: dict[str, Any] | None = None
    for mass in masses:
        rcfg = _rig_cfg(cfg, mass, duration_s, warmup_s)
        person_runs = []
        for r in range(repeats):
            s = int(seed) + r
            dt = float(rcfg.run.dt_exchange)
            fs = 1.0 / dt
            n_w = round(float(rcfg.run.warmup_s) / dt)
            n_r = round(float(rcfg.run.duration_s) / dt)
            t, a = generate_input(cls, n_w, n_r, round(1.5 * fs) + 2, fs, s)
            res = simulate(rcfg, plant=Plant(rcfg, floor=(t, a)))
            ev = evaluate(res.seat_acc, res.fs, floor=res.floor_acc, cfg=rcfg)
            chk = input_check(res.floor_acc, res.fs, cls)
            where = f"{mass:g} kg, repeat {r + 1}"
            found += _end_stop_findings(res, "SEAT test", "seat", where)
            # the trial record's own invalid findings (too short, a blow-up, ...): its a_w, so the SEAT too
            found += [replace(f, message=f"SEAT test: {f.message}", source="SEAT test",
                              invalidates=tuple(dict.fromkeys((*f.invalidates, "seat"))))
                      for f in ev.findings if f.severity == "invalid"]
            if not chk["within"]:
                found.append(finding(
                    "RIG_INPUT_TOLERANCE",
                    f"SEAT test, {where}: platform input off its class {cls.name}: PSD "
                    f"{100 * chk['max_dev']:.1f} % of the peak from the target in a 1/3-octave band "
                    f"(tolerance {100 * cls.tolerance:g} %), r.m.s. {chk['rms_error_pct']:+.2f} %",
                    value=100.0 * chk["max_dev"], limit=100.0 * cls.tolerance, unit="%", source=where,
                    clause="ISO 10326-1 input tolerance (as implemented by the HVLab toolbox)"))
            hits = int((res.plant_stats or {}).get("end_stop_hits", 0))
            row = {"mass_kg": float(mass), "repeat": r + 1, "seed": s, "a_w_seat": ev.a_w,
                   "a_w_floor": ev.floor_a_w, "seat_pct": ev.seat_value,
                   "a_rms_floor": float(np.std(res.floor_acc)),
                   "vdv_seat": ev.vdv, "end_stop_hits": hits, "max_abs_e_m": float(np.max(np.abs(res.e))),
                   "input_check": chk}
            runs.append(row)
            person_runs.append(row)
            if keep_arrays and arrays is None:
                ps, pf = welch_psd(res.seat_acc, res.fs), welch_psd(res.floor_acc, res.fs)
                arrays = {"f": ps.f, "G_seat": ps.G, "G_floor": pf.G, "G_target": cls.psd(ps.f),
                          "mass_kg": float(mass)}
        aw_s = np.array([x["a_w_seat"] for x in person_runs])
        aw_f = np.array([x["a_w_floor"] for x in person_runs])
        per = aw_s / aw_f
        persons.append({"mass_kg": float(mass), "a_w_seat": float(aw_s.mean()),
                        "a_w_floor": float(aw_f.mean()),
                        "seat_ratio": float(aw_s.mean() / aw_f.mean()),
                        "seat_ratio_runs": [float(x) for x in per],
                        "seat_ratio_spread": float(per.max() - per.min()) if per.size > 1 else 0.0,
                        "end_stop_hits": int(sum(x["end_stop_hits"] for x in person_runs))})
    return {"runs": runs, "persons": persons, "findings": merge(found), "arrays": arrays}


# --- the damping test ---------------------------------------------------------------------------------------

def _dwell(cfg: Any, mass: float, f_hz: float, amp_m: float, d: dict[str, Any]) -> tuple[float, Any]:
    """One sine dwell: the seat/platform ratio of the fundamental amplitudes over whole periods; the run."""
    from compactor_ros.sim import simulate

    period = 1.0 / f_hz
    dt = float(cfg.run.dt_exchange)
    # whole exchanges (config cross-check); the lock-in below uses whole periods inside the record
    warm = round(round(max(d["warm_periods"] * period, d["warm_min_s"]) / dt) * dt, 9)
    rec = round(max(round(d["record_periods"] * period / dt) * dt, 1.0), 9)
    acc_amp = amp_m * (2.0 * math.pi * f_hz) ** 2  # z = −(A/ω²) sin ωt: displacement amplitude amp_m
    rcfg = cfg.with_overrides({"rig.kind": "sine", "seat.mass": float(mass), "rig.freq_hz": float(f_hz),
                               "rig.amp_ms2": float(acc_amp), "run.warmup_s": float(warm),
                               "run.duration_s": float(rec)})
    res = simulate(rcfg)
    t = res.t
    n_whole = math.floor((t[-1] - t[0]) * f_hz + 1e-9)
    m = t <= t[0] + n_whole * period + 0.5 * dt
    w = np.exp(-2j * math.pi * f_hz * t[m])
    seat = abs(np.sum(res.seat_acc[m] * w))
    floor = abs(np.sum(res.floor_acc[m] * w))
    return float(seat / floor), res


def damping_test(cfg: Any, mass: float, settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """Transmissibility at the seat's resonance by sine dwells (module docstring).

    The grid is logarithmic over [f_lo, f_hi] (``points``), then ``refine`` points between the neighbours of
    the largest ratio; a parabola through the three largest points in log f gives the resonance frequency and
    the transmissibility there (bounded by the largest measured ratio when the parabola is not concave).
    Returns ``resonance_hz``, ``transmissibility``, ``grid`` (f, ratio), ``settings``, ``findings``.
    """
    d = {**DAMPING, **(settings or {})}
    if not (0 < d["f_lo_hz"] < d["f_hi_hz"]):
        raise ConfigError(f"damping test: band must be 0 < f_lo < f_hi, got {d['f_lo_hz']}-{d['f_hi_hz']} Hz")
    if not d["amplitude_m"] > 0:
        raise ConfigError(f"--damping-amplitude must be > 0 m, got {d['amplitude_m']}")
    a_top = d["amplitude_m"] * (2.0 * math.pi * d["f_hi_hz"]) ** 2
    a_max = float(cfg.param("rig.amp_ms2").limits[1])
    if a_top > a_max:
        raise ConfigError(f"--damping-amplitude: ±{d['amplitude_m']:g} m at {d['f_hi_hz']:g} Hz needs "
                          f"{a_top:.0f} m/s^2, above the rig's {a_max:g} m/s^2 (rig.amp_ms2): lower the "
                          "amplitude or the top of --damping-band")
    fs = np.geomspace(d["f_lo_hz"], d["f_hi_hz"], int(d["points"]))
    found: list[Finding] = []
    pts: dict[float, float] = {}

    def run(f: float) -> None:
        ratio, res = _dwell(cfg, mass, float(f), float(d["amplitude_m"]), d)
        pts[float(f)] = ratio
        found.extend(_end_stop_findings(res, "damping test", "transmissibility", f"{mass:g} kg, {f:.3g} Hz"))

    for f in fs:
        run(f)
    i = int(np.argmax([pts[float(f)] for f in fs]))
    lo = fs[max(i - 1, 0)]
    hi = fs[min(i + 1, fs.size - 1)]
    for f in np.geomspace(lo, hi, int(d["refine"]) + 2)[1:-1]:
        run(f)
    f_all = np.array(sorted(pts))
    r_all = np.array([pts[f] for f in f_all])
    j = int(np.argmax(r_all))
    f_res, t_res = float(f_all[j]), float(r_all[j])
    if 0 < j < f_all.size - 1:
        x = np.log(f_all[j - 1:j + 2])
        c2, c1, c0 = np.polyfit(x, r_all[j - 1:j + 2], 2)
        if c2 < 0:
            xv = -c1 / (2 * c2)
            if x[0] <= xv <= x[2]:
                f_res, t_res = float(math.exp(xv)), float(max(c0 + c1 * xv + c2 * xv * xv, r_all[j]))
    edge = j in (0, f_all.size - 1)
    return {"mass_kg": float(mass), "resonance_hz": f_res, "transmissibility": t_res,
            "resonance_at_band_edge": bool(edge), "grid": {"f_hz": f_all.tolist(), "ratio": r_all.tolist()},
            "settings": d, "findings": merge(found)}


# --- the whole test -----------------------------------------------------------------------------------------

def _verdict(value: float, limit: float | None, held: list[str]) -> str:
    if held:
        return not_evaluated(held)
    if limit is None:
        return not_evaluated(["TEST_LIMIT_MISSING"])
    return "pass" if value <= limit else "fail"


def run_seat_test(cfg: Any, cls: InputClass, limits: Limits, *, masses: Sequence[float] | None = None,
                  repeats: int = DEFAULTS["repeats"], duration_s: float = DEFAULTS["duration_s"],
                  warmup_s: float = DEFAULTS["warmup_s"], seed: int = DEFAULTS["seed"],
                  damping: dict[str, Any] | None = None, keep_arrays: bool = False) -> dict[str, Any]:
    """The SEAT test and the damping test of ``run.seat`` for every test person; verdicts against ``limits``.

    Returns the JSON-able report (``class``, ``seat``, ``test``, ``runs``, ``persons``, ``seat_test``,
    ``damping_test``, ``verdict``, ``warnings``, ``valid``, ``verdicts_withheld``; ``_arrays`` with
    ``keep_arrays``).
    """
    masses = [float(cfg.seat.mass)] if not masses else [float(m) for m in masses]
    for m in masses:
        if not (math.isfinite(m) and 30.0 <= m <= 200.0):
            raise ConfigError(f"--mass {m:g}: seat.mass must be within 30-200 kg")
    sr = seat_runs(cfg, cls, masses, repeats=repeats, duration_s=duration_s, warmup_s=warmup_s, seed=seed,
                   keep_arrays=keep_arrays)
    damp = [damping_test(cfg, m, damping) for m in masses]
    found: list[Finding] = list(sr["findings"])
    for dres in damp:
        found += dres["findings"]
        if dres["resonance_at_band_edge"]:
            st = dres["settings"]
            found.append(finding(
                "RESONANCE_AT_BAND_EDGE",
                f"damping test, {dres['mass_kg']:g} kg: the largest ratio "
                f"({dres['transmissibility']:.3f}) is at {dres['resonance_hz']:.3g} Hz, the edge of the "
                f"{st['f_lo_hz']:g}-{st['f_hi_hz']:g} Hz "
                "grid: no resonance inside it", value=dres["resonance_hz"], unit="Hz",
                source=f"{dres['mass_kg']:g} kg"))
    seat_worst = max(sr["persons"], key=lambda p: p["seat_ratio"])
    damp_worst = max(damp, key=lambda x: x["transmissibility"])
    if limits.seat is None:
        found.append(finding("TEST_LIMIT_MISSING",
                             f"no SEAT limit for class {cls.name}: ISO 7096's limits were not found in the "
                             "sources of this product; give --seat-limit or a --classes file",
                             source="SEAT test"))
    if limits.damping is None:
        found.append(finding("TEST_LIMIT_MISSING",
                             "no damping-test limit: ISO 7096's limit was not found in the sources of this "
                             "product; give --damping-limit or a --classes file", source="damping test"))
    found = merge(found)
    held = withheld(found)
    seat_v = _verdict(seat_worst["seat_ratio"], limits.seat, held.get("seat", []))
    damp_v = _verdict(damp_worst["transmissibility"], limits.damping, held.get("transmissibility", []))
    if "fail" in (seat_v, damp_v):
        overall = "fail"
    elif seat_v == damp_v == "pass":
        overall = "pass"
    else:
        codes = [*held.get("seat", []), *held.get("transmissibility", [])]
        if limits.seat is None or limits.damping is None:
            codes.append("TEST_LIMIT_MISSING")
        overall = not_evaluated(sorted(set(codes)))
    seat_kind = str(cfg.run.seat)
    notes = []
    from compactor_ros.catalogue import has_controller

    if has_controller(seat_kind):
        notes.append("ISO 7096:2020 has a separate damping test for active and semi-active suspensions "
                     "(5.5.3) whose procedure was not found: this seat got the passive damping test")
    report: dict[str, Any] = {
        "class": cls.describe(),
        "seat": seat_kind,
        "test": {"masses_kg": masses, "repeats": int(repeats), "duration_s": float(duration_s),
                 "warmup_s": float(warmup_s), "seed": int(seed),
                 "sources": {"repeats": "ISO 10326-1 (three trials per test person, SEAT from the mean a_w)",
                             "duration_s": "product choice (not found in the sources)",
                             "masses_kg": "the config's seat.mass unless given (ISO 7096's test persons were "
                                          "not found)",
                             "damping_input": "product choice (not found in the sources)"}},
        "runs": sr["runs"],
        "persons": sr["persons"],
        "seat_test": {"seat_ratio": seat_worst["seat_ratio"], "seat_pct": 100.0 * seat_worst["seat_ratio"],
                      "worst_mass_kg": seat_worst["mass_kg"], "limit": limits.seat,
                      "limit_source": limits.source if limits.seat is not None else None, "verdict": seat_v},
        "damping_test": {"per_mass": [{k: v for k, v in x.items() if k != "findings"} for x in damp],
                         "resonance_hz": damp_worst["resonance_hz"],
                         "transmissibility": damp_worst["transmissibility"],
                         "worst_mass_kg": damp_worst["mass_kg"],
                         "limit": limits.damping,
                         "limit_source": limits.source if limits.damping is not None else None,
                         "verdict": damp_v},
        "verdict": overall,
        "notes": notes,
        "warnings": [f.to_dict() for f in found],
        "valid": not any(f.severity == "invalid" for f in found),
        "verdicts_withheld": held,
    }
    if keep_arrays:
        report["_arrays"] = sr["arrays"]
    return report
