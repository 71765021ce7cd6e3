"""Findings: why a result is not (fully) valid, each with a stable code, a severity and one line of text.

Every check of the product (input units, sample rate, record length, saturation, dead channels, gaps,
coherence, end-stops, force limits, a stale real-time command, an interrupted run, a design on its bounds)
reports a :class:`Finding`. The codes, what each means and which verdicts it withholds are the one table
:data:`CODES` (docs/validity.md lists them; a test keeps the two equal). Two severities:

- ``warning``: the numbers stand, flagged; every report prints the line next to the verdict.
- ``invalid``: the verdicts the code names (comfort class, health zone, EU action value, the basic-method
  verdict, a design's feasibility, ...) are withheld: reported as ``not evaluated: CODE`` instead.

What cannot be evaluated at all is refused: :class:`ValidityError`, a one-line user error (exit 2) that
carries its code as well. ``--strict`` turns any finding into exit code :data:`STRICT_EXIT`.

A leaf module: the standard library only, so numerics, nodes and the CLI share it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from compactor_ros.errors import CompactorError

__all__ = [
    "BOUND_FRACTION",
    "CODES",
    "EXPOSURE_VERDICTS",
    "SEVERITIES",
    "STRICT_EXIT",
    "VERDICTS",
    "VERDICT_FIELDS",
    "CodeInfo",
    "Finding",
    "ValidityError",
    "bound_sides",
    "exit_code",
    "finding",
    "findings_from",
    "findings_lines",
    "gate",
    "merge",
    "not_evaluated",
    "withheld",
]

#: Exit code of a command run with ``--strict`` whose result carries any finding (docs/validity.md).
STRICT_EXIT = 5
SEVERITIES = ("warning", "invalid")
#: The verdicts a finding can withhold.
VERDICTS = ("validity", "comfort", "health", "eu", "seat", "transmissibility", "design", "run", "fit")
#: Fields of an evaluation dict (ComfortResult.to_dict) that carry each verdict: withheld ones are
#: replaced by ``not evaluated: ...`` (text fields) or None (yes/no fields).
VERDICT_FIELDS: dict[str, tuple[str, ...]] = {
    "validity": ("validity", "basic_method_adequate"),
    "comfort": ("comfort",),
    "health": ("health_zone", "vdv_zone"),
    "eu": ("eu_action_exceeded", "eu_limit_exceeded", "eu_vdv_action_exceeded", "eu_vdv_limit_exceeded",
           # the daily exposure's times to reach the action and limit values are the same verdicts in hours
           "hours_to_a8_action", "hours_to_a8_limit", "hours_to_vdv_action", "hours_to_vdv_limit"),
    "seat": (),
    "transmissibility": (),
    "design": (),
    "run": (),
    "fit": (),
}
#: The verdicts of an evaluation of exposure: what a finding that voids the record's meaning withholds.
EXPOSURE_VERDICTS = ("validity", "comfort", "health", "eu")
_ALL_EXPOSURE = EXPOSURE_VERDICTS  # short, for the table below


@dataclass(frozen=True)
class CodeInfo:
    """One code of the table: its default severity, the verdicts it withholds when invalid, a title."""

    severity: str
    invalidates: tuple[str, ...]
    title: str


#: Every finding code (docs/validity.md, one section per code: criterion, threshold, why).
CODES: dict[str, CodeInfo] = {
    # --- input: units, time base, timing (measure.py, bag/csvfile.py) -------------------------------
    "TIME_UNIT": CodeInfo("invalid", _ALL_EXPOSURE, "time column's unit contradicts the sample interval"),
    "ACC_UNIT": CodeInfo("invalid", _ALL_EXPOSURE, "acceleration unit contradicts the values (g vs m/s²)"),
    "GRAVITY_MEAN": CodeInfo("warning", (), "mean acceleration far from 0 after gravity handling"),
    "GRAVITY_STATE": CodeInfo("invalid", _ALL_EXPOSURE, "gravity said included/removed against the values"),
    "AXIS_ORIENTATION": CodeInfo("invalid", _ALL_EXPOSURE, "gravity on a horizontal axis: the sensor's "
                                 "vertical is not its z"),
    "GAPS": CodeInfo("warning", (), "gaps in the time stamps, bridged by interpolation"),
    "JITTER": CodeInfo("warning", (), "irregular sample intervals, resampled"),
    "STAMP_ORDER": CodeInfo("warning", (), "out-of-order or duplicate time stamps"),
    "FLOOR_COVERAGE": CodeInfo("warning", ("seat",), "floor record does not cover the seat record"),
    "EXCLUDED_SAMPLES": CodeInfo("warning", (), "samples excluded as faulty"),
    # --- signal (comfort/checks.py) --------------------------------------------------------------------
    "RATE_TOO_LOW": CodeInfo("invalid", _ALL_EXPOSURE, "sample rate too low for the weighting"),
    "RATE_BAND_TRUNCATED": CodeInfo("warning", (), "Nyquist frequency below the top of the ISO band"),
    "RECORD_TOO_SHORT": CodeInfo("invalid", _ALL_EXPOSURE, "record too short for MTVV/VDV and exposure"),
    "PSD_RESOLUTION": CodeInfo("warning", (), "record shorter than one PSD segment: coarser resolution"),
    "PSD_FEW_AVERAGES": CodeInfo("warning", (), "PSD from fewer than 3 Welch averages"),
    "SATURATED": CodeInfo("invalid", (*_ALL_EXPOSURE, "seat"), "saturated (clipped) channel"),
    "CHANNEL_DEAD": CodeInfo("invalid", (*_ALL_EXPOSURE, "seat"), "dead channel (no signal)"),
    "CHANNEL_STUCK": CodeInfo("warning", (), "channel stuck at one value for stretches"),
    "NON_FINITE": CodeInfo("invalid", (*_ALL_EXPOSURE, "seat"), "NaN or infinite values"),
    "VALUE_IMPLAUSIBLE": CodeInfo("warning", (), "weighted r.m.s. beyond any seated whole-body vibration"),
    # --- transmissibility (comfort/transmissibility.py, cli/sim.py) ------------------------------------
    "LOW_COHERENCE": CodeInfo("warning", ("transmissibility",), "low seat/floor coherence"),
    "TRANSFER_FEW_AVERAGES": CodeInfo("warning", ("transmissibility",),
                                      "transmissibility from fewer than 3 Welch averages"),
    # --- simulated runs and designs (sim/, study/) ----------------------------------------------------
    "END_STOP_CONTACT": CodeInfo("warning", ("transmissibility",), "the seat hit its end-stops"),
    "FORCE_AT_LIMIT": CodeInfo("warning", (), "actuator force at its limit"),
    "NUMERICAL_BLOWUP": CodeInfo("invalid", (*_ALL_EXPOSURE, "seat", "transmissibility", "design"),
                                 "the integration left the model's domain"),
    "OPTIMUM_AT_BOUND": CodeInfo("warning", (), "design optimum on a range bound"),
    "STATIC_SAG": CodeInfo("invalid", ("design",), "static deflection exceeds the clearance"),
    "DESIGN_INFEASIBLE": CodeInfo("invalid", ("design",), "design violates a constraint"),
    # --- calibration (study/calibration/calibrate.py) ------------------------------------------------
    "FIT_POOR": CodeInfo("warning", (), "the fitted model explains little of the record"),
    "FIT_AT_BOUND": CodeInfo("warning", (), "a fitted parameter on a bound of its range"),
    # --- seat laboratory test (study/seattest.py) -----------------------------------------------------
    "RIG_INPUT_TOLERANCE": CodeInfo("invalid", ("seat",), "seat-rig input outside its class tolerance"),
    "RESONANCE_AT_BAND_EDGE": CodeInfo("invalid", ("transmissibility",),
                                       "no resonance inside the damping-test band"),
    "TEST_LIMIT_MISSING": CodeInfo("warning", (), "acceptance limit of a test not known"),
    # --- graph and real-time runs (nodes/, cli/run.py) ------------------------------------------------
    "COMMAND_STALE": CodeInfo("invalid", ("run",), "steps ran without a fresh command (safe state)"),
    "COMMAND_FRESH_LOW": CodeInfo("warning", (), "fresh command on too few steps"),
    "FALLBACK_STEPS": CodeInfo("invalid", ("run",), "lock-step steps on the fallback command"),
    "RUN_INTERRUPTED": CodeInfo("warning", (), "run stopped before its planned end"),
    "SAMPLES_LOST": CodeInfo("warning", (), "samples lost in transport"),
}


class ValidityError(CompactorError):
    """A result that cannot be evaluated at all: one line ``... (CODE)``, exit 2, no number printed."""

    def __init__(self, code: str, message: str) -> None:
        if code not in CODES:
            raise ValueError(f"unknown finding code {code!r}")
        super().__init__(f"{message} [{code}]")
        self.code = code


@dataclass(frozen=True)
class Finding:
    """One fired check. ``message`` is one line naming the number and the criterion that fired."""

    code: str
    message: str
    severity: str
    invalidates: tuple[str, ...] = ()
    value: float | None = None
    limit: float | None = None
    unit: str | None = None
    source: str | None = None        #: the channel, topic, column or part of a run it concerns
    clause: str | None = None        #: the standard's clause or the product rule (docs/validity.md)
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON form: code, severity, message, then whatever is known (value, limit, unit, ...)."""
        d: dict[str, Any] = {"code": self.code, "severity": self.severity, "message": self.message}
        for k in ("value", "limit", "unit", "source", "clause"):
            v = getattr(self, k)
            if v is not None:
                d[k] = v if not (isinstance(v, float) and not math.isfinite(v)) else None
        if self.invalidates and self.severity == "invalid":
            d["invalidates"] = list(self.invalidates)
        d.update(self.extra)
        return d

    def line(self) -> str:
        """``CODE (severity): message`` for text reports."""
        return f"{self.code} ({self.severity}): {self.message}"


def finding(code: str, message: str, *, severity: str | None = None,
            invalidates: Sequence[str] | None = None, **kw: Any) -> Finding:
    """A finding of a code of :data:`CODES` (its default severity and verdicts unless given)."""
    info = CODES.get(code)
    if info is None:
        raise ValueError(f"unknown finding code {code!r}")
    sev = info.severity if severity is None else severity
    if sev not in SEVERITIES:
        raise ValueError(f"severity {sev!r} is not one of {SEVERITIES}")
    inv = tuple(info.invalidates if invalidates is None else invalidates)
    bad = [v for v in inv if v not in VERDICTS]
    if bad:
        raise ValueError(f"unknown verdict {bad[0]!r}")
    extra = {k: kw.pop(k) for k in list(kw) if k not in ("value", "limit", "unit", "source", "clause")}
    return Finding(code=code, message=message, severity=sev, invalidates=inv, extra=extra, **kw)


def findings_from(items: Iterable[Mapping[str, Any] | Finding]) -> list[Finding]:
    """Findings back from their JSON form (e.g. a node's summary), unknown keys kept in ``extra``."""
    out = []
    for it in items:
        if isinstance(it, Finding):
            out.append(it)
            continue
        d = dict(it)
        inv = d.pop("invalidates", None)
        known = {k: d.pop(k) for k in ("value", "limit", "unit", "source", "clause") if k in d}
        code, msg, sev = d.pop("code"), d.pop("message"), d.pop("severity", None)
        out.append(finding(code, msg, severity=sev, invalidates=inv if inv is not None else None,
                           **known, **d))
    return out


def merge(*groups: Iterable[Finding] | None) -> list[Finding]:
    """Findings of several checks in order, the same (code, source, message) once."""
    seen: set[tuple[str, str | None, str]] = set()
    out = []
    for g in groups:
        for f in g or ():
            key = (f.code, f.source, f.message)
            if key not in seen:
                seen.add(key)
                out.append(f)
    return out


def withheld(findings: Iterable[Finding]) -> dict[str, list[str]]:
    """``{verdict: [codes]}`` of the verdicts that invalid findings withhold."""
    out: dict[str, list[str]] = {}
    for f in findings:
        if f.severity != "invalid":
            continue
        for v in f.invalidates:
            codes = out.setdefault(v, [])
            if f.code not in codes:
                codes.append(f.code)
    return out


def not_evaluated(codes: Sequence[str]) -> str:
    """The text that stands where a withheld verdict would be."""
    return "not evaluated: " + ", ".join(codes)


def gate(d: dict[str, Any], findings: Sequence[Finding]) -> dict[str, Any]:
    """An evaluation dict with its findings: ``warnings`` (JSON form), ``valid`` (no invalid finding),
    ``verdicts_withheld`` ({verdict: codes}) and each withheld verdict field replaced (text fields by
    ``not evaluated: CODES``, yes/no fields by None). Returns ``d`` (changed in place)."""
    held = withheld(findings)
    for verdict, codes in held.items():
        for key in VERDICT_FIELDS.get(verdict, ()):
            if key not in d:
                continue
            d[key] = None if isinstance(d[key], bool) or d[key] is None else not_evaluated(codes)
    d["warnings"] = [f.to_dict() for f in findings]
    d["valid"] = not any(f.severity == "invalid" for f in findings)
    d["verdicts_withheld"] = held
    return d


def findings_lines(findings: Iterable[Finding | Mapping[str, Any]], indent: str = "  ") -> list[str]:
    """One text line per finding (``CODE (severity): message``), for reports."""
    out = []
    for f in findings:
        if isinstance(f, Finding):
            out.append(indent + f.line())
        else:
            out.append(f"{indent}{f['code']} ({f.get('severity', 'warning')}): {f['message']}")
    return out


#: OPTIMUM_AT_BOUND and FIT_AT_BOUND: a searched value closer to a bound than this fraction of its range.
BOUND_FRACTION = 0.01


def bound_sides(x: float, lo: float, hi: float) -> list[tuple[str, float]]:
    """The bounds of [lo, hi] that ``x`` lies on, within :data:`BOUND_FRACTION` of the range: ``[('lower',
    lo)]``, ``[('upper', hi)]``, both for a very narrow range, or none (OPTIMUM_AT_BOUND, FIT_AT_BOUND)."""
    tol = BOUND_FRACTION * (hi - lo)
    return [(side, b) for side, b in (("lower", lo), ("upper", hi)) if abs(x - b) <= tol]


def exit_code(findings: Iterable[Finding | Mapping[str, Any]], strict: bool, ok: int = 0) -> int:
    """``STRICT_EXIT`` when ``strict`` and there is any finding, else ``ok``."""
    return STRICT_EXIT if strict and any(True for _ in findings) else ok
