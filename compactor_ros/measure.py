"""One measurement path: any source → a checked, uniform record → the ISO 2631-1 evaluation with findings.

Every route that turns recorded accelerations into comfort numbers goes through here, so every route runs
the same checks (docs/comfort.md, "the measurement path"; docs/validity.md):

1. **A source** becomes a :class:`Measurement`: :func:`from_bag` (any rosbag2 bag: the seat IMU topic of a
   run, its cab floor), :func:`from_csv` (a logger's CSV: units from the header or stated, columns by name),
   :func:`from_arrays` (the Python API: arrays in a stated unit, gravity included or removed). Each states
   its units and gravity, refuses what contradicts them (ValidityError: TIME_UNIT, ACC_UNIT,
   GRAVITY_STATE), puts the samples on one uniform grid (resampling jittered stamps, bridging gaps) and
   records what that took (GAPS, JITTER, STAMP_ORDER, FLOOR_COVERAGE findings).
2. **The evaluation** (:func:`evaluate_measurement`): :func:`compactor_ros.comfort.evaluate` on the
   vertical seat channel with the floor (SEAT) and the horizontal channels (a_v, the dominant axis of
   A(8)), whose own checks (rate, length, saturation, dead or stuck channels, the mean) join the source's;
   each axis's a_w (W_k for z, W_d for x and y), VDV, MTVV and SEAT; verdicts an invalid finding withholds
   read ``not evaluated: CODE``. The metrics node runs the same checks on its stream
   (:class:`compactor_ros.comfort.ComfortAccumulator`).

``compactor analyze`` and ``compactor calibrate`` only format what these functions return. Pure: no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from compactor_ros.errors import BagError, ConfigError
from compactor_ros.validity import EXPOSURE_VERDICTS, Finding, ValidityError, finding, gate, merge

__all__ = [
    "AXES",
    "EVALUATION_KEYS",
    "GAP_INVALID_FRACTION",
    "JITTER_WARN_FRACTION",
    "Measurement",
    "analyze_bag",
    "analyze_csv",
    "analyze_file",
    "evaluate_measurement",
    "from_arrays",
    "from_bag",
    "from_csv",
    "timing_findings",
]

#: Axes of a seat record, in the order they are reported.
AXES = ("x", "y", "z")
#: Recorded settings that change the evaluation; a recorded value that differs from the one used warns.
EVALUATION_KEYS = ("gravity", "comfort")
#: Gaps bridged by interpolation: invalid when they cover more than this fraction of the record, or when
#: one is longer than one running-r.m.s. window τ (a straight line replaces a second of vibration).
GAP_INVALID_FRACTION = 0.05
#: Out-of-order or repeated stamps on more than this share of the messages: the stamps do not give the
#: samples' times (a clock coarser than the sample interval, two publishers on one topic), no verdict.
STAMP_INVALID_FRACTION = 0.01
#: Sample-interval jitter (standard deviation) above this fraction of the median interval is reported: the
#: resampling interpolates between irregular stamps, and timing error becomes amplitude error at high f.
JITTER_WARN_FRACTION = 0.05


@dataclass
class Measurement:
    """A checked record of one seat (and cab-floor) sensor on a uniform grid, in m/s², gravity removed.

    ``seat``/``floor``: ``{axis: samples}`` (``z`` always; ``x``, ``y`` when measured). ``findings`` are
    the source's (units, timing); ``notes`` what was detected or assumed; ``info`` the source's own
    description (timing report, CSV columns, bag run metadata, message counts).
    """

    source: str                        #: 'rosbag2' | 'csv' | 'arrays'
    path: str | None
    name: str                          #: seat topic or column
    fs_hz: float
    t0_s: float                        #: time of the first sample from the first stamp (after --skip)
    seat: dict[str, np.ndarray]
    floor: dict[str, np.ndarray] | None = None
    floor_name: str | None = None
    gravity_in_source: str = "removed"  #: how the source gave z: 'included' | 'removed'
    gravity_subtracted: float = 0.0     #: what was subtracted from z [m/s²]
    raw_z_mean: float = 0.0             #: the seat z column/topic mean as in the source [m/s²]
    findings: list[Finding] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.seat["z"].size)

    @property
    def duration_s(self) -> float:
        return self.n / self.fs_hz

    @property
    def axes(self) -> tuple[str, ...]:
        return tuple(a for a in AXES if a in self.seat)


# --- timing -----------------------------------------------------------------------------------------------
def timing_findings(u: Any, name: str, *, tau_s: float = 1.0, out_of_order: int = 0,
                    duplicates: int = 0) -> list[Finding]:
    """What putting the stamps on a grid took: GAPS (invalid above GAP_INVALID_FRACTION of the record or a
    gap longer than τ), JITTER (std above JITTER_WARN_FRACTION of the median interval), STAMP_ORDER."""
    out = []
    span = u.n / u.fs_hz
    if u.gaps:
        total = sum(g for _, g in u.gaps)
        longest = max(g for _, g in u.gaps)
        frac = total / span if span > 0 else 1.0
        bad = frac > GAP_INVALID_FRACTION or longest > tau_s
        out.append(finding(
            "GAPS",
            f"{name}: {len(u.gaps)} gap(s) in the stamps, {total:.4g} s in all ({100 * frac:.2g} % of the "
            f"record, longest {longest:.4g} s), bridged by linear interpolation (no vibration inside them)"
            + (f"; over {100 * GAP_INVALID_FRACTION:g} % or longer than tau = {tau_s:g} s: no verdict"
               if bad else ""),
            severity="invalid" if bad else "warning", invalidates=EXPOSURE_VERDICTS if bad else (),
            value=100 * frac, limit=100 * GAP_INVALID_FRACTION, unit="%", source=name,
            gaps=len(u.gaps), longest_gap_s=longest))
    if u.median_dt_s > 0 and u.jitter_std_s > JITTER_WARN_FRACTION * u.median_dt_s:
        out.append(finding(
            "JITTER",
            f"{name}: sample intervals jitter by {1e3 * u.jitter_std_s:.3g} ms (std, "
            f"{100 * u.jitter_std_s / u.median_dt_s:.2g} % of the {1e3 * u.median_dt_s:.3g} ms median, above "
            f"{100 * JITTER_WARN_FRACTION:g} %): resampled by linear interpolation; timing error becomes "
            "amplitude error at high frequency",
            value=100 * u.jitter_std_s / u.median_dt_s, limit=100 * JITTER_WARN_FRACTION, unit="%",
            source=name))
    if out_of_order or duplicates:
        share = (out_of_order + duplicates) / max(u.n + duplicates, 1)
        bad = share > STAMP_INVALID_FRACTION
        why = ""
        if bad and duplicates:
            per = (u.n + duplicates) / u.n
            why = (f"; {100 * share:.3g} % of the messages: {per:.3g} messages per distinct stamp, so the "
                   f"record was evaluated at {u.fs_hz:.4g} Hz from one message in {per:.3g} (a stamp clock "
                   "coarser than the sample interval, or two publishers on one topic?): no verdict")
        elif bad:
            why = f"; {100 * share:.3g} % of the messages: no verdict"
        out.append(finding("STAMP_ORDER", f"{name}: {out_of_order} out-of-order stamp(s) (sorted), "
                           f"{duplicates} duplicate(s) (first kept){why}", value=100 * share,
                           limit=100 * STAMP_INVALID_FRACTION, unit="%", source=name,
                           severity="invalid" if bad else "warning",
                           invalidates=EXPOSURE_VERDICTS if bad else ()))
    return out


def _measured(series: Any, axis: str) -> bool:
    """Horizontal channels that are exactly zero in every sample were not measured (a vertical-only IMU
    message, the simulated seat): they are left out, with a note, rather than reported as dead."""
    v = getattr(series, f"a{axis}")
    return bool(np.any(v != 0.0))


def _grid(seat: Any, floor: Any, name: str, floor_name: str | None, skip: float, g: float,
          gravity: str, tau_s: float, findings: list[Finding], notes: list[str]
          ) -> tuple[Any, int, dict[str, np.ndarray], dict[str, np.ndarray] | None]:
    """The seat series on its uniform grid after ``skip`` (and the floor on the same grid): m/s², gravity
    removed (``gravity``: how the series gives z)."""
    u = seat.uniform()
    n0 = round(skip * u.fs_hz)
    if n0 >= u.n - 1:
        raise BagError(f"{seat.path}: --skip {skip} s leaves no samples (record is {u.n / u.fs_hz:.3f} s)")
    findings += timing_findings(u, name, tau_s=tau_s, out_of_order=seat.out_of_order,
                                duplicates=seat.duplicates)
    sub = g if gravity == "included" else 0.0
    axes = [a for a in ("x", "y") if _measured(seat, a)]
    missing = [a for a in ("x", "y") if a not in axes]
    if missing:
        notes.append(f"seat {' and '.join(missing)} zero in every sample: not measured (vertical only)")
    sig = {a: u.channels[f"a{a}"][n0:] for a in axes}
    sig["z"] = u.channels["az"][n0:] - sub   # REP-145: z includes +g
    for a in axes:  # ISO 2631-1 4.1 (basicentric axes): gravity acts along z alone
        m = float(np.mean(sig[a]))
        if abs(m) > 0.5 * g:
            raise ValidityError(
                "AXIS_ORIENTATION",
                f"{name}: mean of the {a} axis {m:.4g} m/s² (> g/2): gravity lies along {a}, so the sensor's "
                f"vertical is its {a} axis, not z (ISO 2631-1 4.1: z vertical through the seat); its z "
                f"(mean {float(np.mean(u.channels['az'][n0:])):.3g} m/s²) would be read as the vertical. "
                "Re-orient the record into the seat's axes (or, for a CSV, choose the vertical column)")
    fl = None
    if floor is not None:
        t_seat = seat.stamp0_ns * 1e-9 + np.arange(u.n) / u.fs_hz
        t_floor = floor.stamp0_ns * 1e-9 + floor.t
        fl = {"z": np.interp(t_seat, t_floor, floor.az)[n0:] - sub}
        for a in ("x", "y"):
            if a in axes and _measured(floor, a):
                fl[a] = np.interp(t_seat, t_floor, getattr(floor, f"a{a}"))[n0:]
        if t_floor[0] > t_seat[n0] + 1.0 / u.fs_hz or t_floor[-1] < t_seat[-1] - 1.0 / u.fs_hz:
            findings.append(finding("FLOOR_COVERAGE", f"{floor_name} does not cover the seat record; edge "
                                    "values held for SEAT (SEAT not evaluated)", source=floor_name,
                                    severity="invalid"))
    return u, n0, sig, fl


# --- sources ------------------------------------------------------------------------------------------
def _gravity_of_bag(path: str, topic: str, mean: float, gravity: str | None, g: float,
                    notes: list[str]) -> str:
    """REP-145 puts gravity in an IMU's z. A stated ``gravity`` is checked against the mean as a CSV
    column's; not stated: ≈ 1 is refused (a driver publishing g: ACC_UNIT), ≈ 0 is a driver that removed
    gravity (noted), anything else is taken as REP-145 (included; a tilted sensor, GRAVITY_MEAN later)."""
    from compactor_ros.bag.csvfile import GRAVITY_TOL_REMOVED, _resolve_gravity

    if gravity is not None or abs(mean - 1.0) <= 0.15:
        return _resolve_gravity(path, topic, mean, gravity, g, ("m/s2", "assumed"), [])
    if abs(mean) <= GRAVITY_TOL_REMOVED * g:
        notes.append(f"{topic}: mean {mean:.4g} m/s² ≈ 0: gravity removed by the driver (REP-145 includes "
                     "it); --gravity to state it")
        return "removed"
    return "included"


def _recorded_differences(meta: Any, cfg: Any, exposure_hours: float | None) -> list[str]:
    """Notes for evaluation settings (``gravity``, ``comfort.*``) the run was recorded with that differ
    from the ones used here (the analysis uses the command's configuration)."""
    tree = meta.config_values()
    if not tree:
        return []
    flat: dict[str, Any] = {}

    def walk(node: Any, prefix: str) -> None:
        for k, v in node.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict):
                walk(v, key + ".")
            else:
                flat[key] = v

    walk({k: tree[k] for k in EVALUATION_KEYS if k in tree}, "")
    if exposure_hours is not None:
        flat.pop("comfort.exposure_hours", None)
    diffs = []
    for key, rec in sorted(flat.items()):
        try:
            used = cfg.get(key)
        except Exception:
            continue
        if used is None or isinstance(used, dict) or rec == used:
            continue
        diffs.append(f"{key}={rec} (used {used})")
    if not diffs:
        return []
    sets = " ".join(f"--set {d.split(' (')[0]}" for d in diffs)
    return [f"the run in {meta.namespace} was recorded with {', '.join(diffs)}; {sets} evaluates it with "
            "the recorded settings"]


def _cfg(cfg: Any) -> Any:
    if cfg is not None:
        return cfg
    from compactor_ros.config import load_config

    return load_config()


def _tau(cfg: Any) -> float:
    return float(cfg.comfort.running_tau_s)


def from_bag(path: str | Path, *, topic: str | None = None, floor_topic: str | None = None,
             gravity: str | None = None, units: str | None = None, skip: float = 0.0, cfg: Any = None,
             exposure_hours: float | None = None) -> Measurement:
    """The seat (and floor) IMU of a bag as a checked Measurement.

    ``topic`` None: ``/seat/imu``, else the bag's one ``*/seat/imu``; ``floor_topic`` None: its sibling
    ``<ns>/cab_floor/imu`` when present. ``gravity`` None: detected from the z mean (REP-145: included);
    ``units`` 'g' / 'mm/s2' for a driver that does not publish m/s². ``exposure_hours`` only decides which
    recorded settings are compared with the ones used.
    """
    from compactor_ros.bag.csvfile import ACC_UNITS
    from compactor_ros.bag.reader import list_topics, read_custom_data, read_imus
    from compactor_ros.bag.runs import run_metadata, seat_topics

    cfg = _cfg(cfg)
    if skip < 0:
        raise BagError(f"--skip must be >= 0 s, got {skip}")
    in_bag = list_topics(path)
    topic, floor_name, ns = seat_topics(in_bag, topic, floor_topic, path=str(path))
    notes: list[str] = []
    if floor_topic is not None and floor_name not in in_bag:
        notes.append(f"floor topic {floor_name} not in the bag: no SEAT value")
        floor_name = None
    # the seat and its floor in one pass over the bag
    seat, *rest = read_imus(path, [topic] + ([floor_name] if floor_name is not None else []))
    floor = rest[0] if rest else None
    meta = run_metadata(read_custom_data(path), ns)
    notes = [*seat.warnings, *meta.warnings, *_recorded_differences(meta, cfg, exposure_hours), *notes]
    if floor is not None:
        notes.extend(w for w in floor.warnings if w not in notes)
    findings: list[Finding] = []
    g = float(cfg.gravity)
    if units is not None:
        from compactor_ros.bag.csvfile import _UNIT_ALIASES

        u = _UNIT_ALIASES.get(units, units)
        if u not in ACC_UNITS:
            raise ConfigError(f"--units: {units!r} is not an acceleration unit ({', '.join(ACC_UNITS)})")
        scale = g if u == "g" else ACC_UNITS[u]
        for s in (seat, floor):
            if s is not None:
                s.ax, s.ay, s.az = s.ax * scale, s.ay * scale, s.az * scale
        notes.append(f"{topic}: accelerations in {u} (--units), converted to m/s²")
    raw_mean = float(np.mean(seat.az))
    grav = _gravity_of_bag(str(path), topic, raw_mean, gravity, g, notes)
    u_grid, n0, sig, fl = _grid(seat, floor, topic, floor_name, skip, g, grav, _tau(cfg), findings, notes)
    info = {"frame_id": seat.frame_id, "messages": seat.count, "out_of_order": seat.out_of_order,
            "duplicates": seat.duplicates, "timing": u_grid.report(), "namespace": ns,
            "run": meta.to_dict() if meta.keys != "none" else None}
    return Measurement(source="rosbag2", path=str(path), name=topic, fs_hz=u_grid.fs_hz,
                       t0_s=n0 / u_grid.fs_hz, seat=sig, floor=fl,
                       floor_name=floor_name if fl is not None else None,
                       gravity_in_source=grav, gravity_subtracted=g if grav == "included" else 0.0,
                       raw_z_mean=raw_mean, findings=findings, notes=notes, info=info)


def from_csv(path: str | Path, *, time_column: str | None = None, seat_column: str | None = None,
             floor_column: str | None = None, gravity: str | None = None, units: str | None = None,
             time_unit: str | None = None, seat_x_column: str | None = None, seat_y_column: str | None = None,
             floor_x_column: str | None = None, floor_y_column: str | None = None, skip: float = 0.0,
             cfg: Any = None, need_floor: bool = False) -> Measurement:
    """A logger's CSV as a checked Measurement (:func:`compactor_ros.bag.csvfile.read_csv`: columns,
    units, gravity; then the same grid and timing checks as a bag)."""
    from compactor_ros.bag.csvfile import read_csv

    cfg = _cfg(cfg)
    if skip < 0:
        raise BagError(f"--skip must be >= 0 s, got {skip}")
    g = float(cfg.gravity)
    c = read_csv(path, time_column=time_column, seat_column=seat_column, floor_column=floor_column,
                 gravity=gravity, g=g, units=units, time_unit=time_unit, seat_x_column=seat_x_column,
                 seat_y_column=seat_y_column, floor_x_column=floor_x_column, floor_y_column=floor_y_column,
                 need_floor=need_floor)
    findings: list[Finding] = []
    notes = list(c.notes)
    # the series is in the IMU convention (+g on z) whatever the file: subtract g
    u, n0, sig, fl = _grid(c.seat, c.floor, c.seat_column, c.floor_column, skip, g, "included", _tau(cfg),
                           findings, notes)
    info = {"frame_id": None, "messages": c.rows, "out_of_order": 0, "duplicates": 0, "timing": u.report(),
            "namespace": None, "run": None, "csv": c.describe()}
    return Measurement(source="csv", path=str(path), name=c.seat_column, fs_hz=u.fs_hz, t0_s=n0 / u.fs_hz,
                       seat=sig, floor=fl, floor_name=c.floor_column if fl is not None else None,
                       gravity_in_source=c.gravity, gravity_subtracted=g if c.gravity == "included" else 0.0,
                       raw_z_mean=c.seat_mean, findings=findings, notes=notes, info=info)


def from_arrays(acc: Any, fs: float, *, floor: Any = None, x: Any = None, y: Any = None,
                units: str = "m/s2", gravity: str = "removed", cfg: Any = None,
                name: str = "seat") -> Measurement:
    """Arrays of the Python API as a checked Measurement: ``acc`` the vertical seat acceleration (``floor``
    the cab floor's, ``x``/``y`` the seat's horizontal ones) at the uniform rate ``fs`` [Hz], in ``units``
    (m/s2, mm/s2 or g) with gravity ``included`` or ``removed`` on z. The unit and gravity statements are
    checked against the mean as for a CSV column (ValidityError ACC_UNIT / GRAVITY_STATE)."""
    from compactor_ros.bag.csvfile import _UNIT_ALIASES, ACC_UNITS, GRAVITY_CHOICES, _resolve_gravity

    cfg = _cfg(cfg)
    g = float(cfg.gravity)
    u = _UNIT_ALIASES.get(units, units)
    if u not in ACC_UNITS:
        raise ConfigError(f"units: {units!r} is not an acceleration unit ({', '.join(ACC_UNITS)})")
    if gravity not in GRAVITY_CHOICES:
        raise ConfigError(f"gravity: {gravity!r} is not one of {', '.join(GRAVITY_CHOICES)}")
    if not (isinstance(fs, (int, float)) and math.isfinite(fs) and fs > 0):
        raise ConfigError(f"sample rate must be a positive number [Hz], got {fs!r}")
    scale = g if u == "g" else ACC_UNITS[u]

    def arr(v: Any, what: str) -> np.ndarray:
        a = np.asarray(v, dtype=float)
        if a.ndim != 1 or a.size < 2:
            raise ConfigError(f"{what}: expected a 1-D array of at least 2 samples, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"{what}: contains NaN or infinite values")
        return a * scale

    z = arr(acc, "seat acceleration")
    raw_mean = float(np.mean(z))
    _resolve_gravity(name, name, raw_mean, gravity, g, (u, "option"), [])
    sub = g if gravity == "included" else 0.0
    seat = {"z": z - sub}
    for a, v in (("x", x), ("y", y)):
        if v is not None:
            seat[a] = arr(v, f"{a} acceleration")
            if seat[a].size != z.size:
                raise ConfigError(f"{a} acceleration: {seat[a].size} samples, the seat has {z.size}")
    fl = None
    if floor is not None:
        fz = arr(floor, "floor acceleration")
        if fz.size != z.size:
            raise ConfigError(f"floor acceleration: {fz.size} samples, the seat has {z.size}")
        fl = {"z": fz - sub}
    return Measurement(source="arrays", path=None, name=name, fs_hz=float(fs), t0_s=0.0, seat=seat, floor=fl,
                       floor_name="floor" if fl is not None else None, gravity_in_source=gravity,
                       gravity_subtracted=sub, raw_z_mean=raw_mean / scale if scale else raw_mean,
                       info={"units": u})


# --- the evaluation -----------------------------------------------------------------------------------
def _as_recorded(f: Finding, offset: float) -> Finding:
    """A SATURATED finding of the seat z channel with its rails also as recorded (gravity included)."""
    rails = f.extra.get("rails_ms2") if f.code == "SATURATED" and f.source == "seat" else None
    if not rails or offset == 0.0:
        return f
    import dataclasses

    shown = ", ".join(f"{r + offset:.4g}" for r in rails)
    return dataclasses.replace(f, message=f"{f.message} [rails as recorded, gravity included: {shown} m/s²]")



def _axis_result(sig: np.ndarray, fs: float, floor: np.ndarray | None, settings: Any, w_name: str,
                 k_health: float, k_comfort: float, exposure_hours: float | None) -> dict[str, Any]:
    """One axis's numbers (its own weighting): a_w, VDV, MTVV, crest factor, SEAT, k·a_w, A(8)."""
    import dataclasses

    from compactor_ros.comfort import evaluate

    r = evaluate(sig, fs, floor=floor, cfg=dataclasses.replace(settings, weighting=w_name),
                 exposure_hours=exposure_hours)
    from compactor_ros.comfort.metrics import a8

    return {"weighting": w_name, "a_w": r.a_w, "vdv": r.vdv, "mtvv": r.mtvv, "crest_factor": r.crest_factor,
            "k_health": k_health, "k_comfort": k_comfort, "a8": a8(r.a_w, r.exposure_hours, k_health),
            "vdv_health": k_health * r.vdv, "seat_value": r.seat_value}


def evaluate_measurement(m: Measurement, cfg: Any = None, *, exposure_hours: float | None = None,
                         keep_arrays: bool = False) -> dict[str, Any]:
    """The ISO 2631-1 evaluation of a Measurement: ``ComfortResult.to_dict()`` of the vertical seat channel
    (with the floor for SEAT and the horizontal channels for a_v and A(8)), ``axes`` (each axis's numbers
    with its weighting), and the source's description; ``warnings`` = every finding of the source and
    the evaluation, verdicts they invalidate withheld (validity.gate)."""
    from compactor_ros.comfort import evaluate
    from compactor_ros.comfort.metrics import HORIZONTAL_WEIGHTING, K_COMFORT, K_HEALTH
    from compactor_ros.comfort.settings import comfort_settings

    cfg = _cfg(cfg)
    res = evaluate(m.seat["z"], m.fs_hz, floor=None if m.floor is None else m.floor["z"],
                   x=m.seat.get("x"), y=m.seat.get("y"), cfg=cfg, exposure_hours=exposure_hours)
    found = merge(m.findings, [_as_recorded(f, m.gravity_subtracted) for f in res.findings])
    res.findings = found
    d = res.to_dict()
    axes: dict[str, Any] = {}
    if len(m.axes) > 1:
        settings = comfort_settings(cfg)
        for i, a in enumerate(AXES):
            if a not in m.seat:
                continue
            w_name = settings.weighting if a == "z" else HORIZONTAL_WEIGHTING
            fl = None if m.floor is None else m.floor.get(a)
            sig = m.seat[a]
            if a != "z":  # a tilt's g·sin(tilt) removed as the mean, as for a_v (comfort/metrics.py)
                sig = sig - float(np.mean(sig))
                fl = None if fl is None else fl - float(np.mean(fl))
            axes[a] = _axis_result(sig, m.fs_hz, fl, settings, w_name, K_HEALTH[i], K_COMFORT[i],
                                   exposure_hours)
        dom = max(axes, key=lambda a: axes[a]["k_health"] * axes[a]["a_w"])
        d["dominant_axis"] = dom
    rec: dict[str, Any] = {"file": m.path, "topic": m.name, "source": m.source, **d}
    info = dict(m.info)
    rec.update({
        "floor_topic": m.floor_name,
        "skip_s": m.t0_s,
        "axes_measured": list(m.axes),
        "axes": axes or None,
        "gravity_subtracted": m.gravity_subtracted,
        "gravity_in_source": m.gravity_in_source,
        "raw_z_mean": m.raw_z_mean,
        "frame_id": info.pop("frame_id", None),
        "messages": info.pop("messages", m.n),
        "out_of_order": info.pop("out_of_order", 0),
        "duplicates": info.pop("duplicates", 0),
        "timing": info.pop("timing", None),
        "namespace": info.pop("namespace", None),
        "run": info.pop("run", None),
        "reduction_vs_baseline_pct": None,
        "reductions_vs_baseline_pct": None,
        "notes": list(m.notes),
        **info,
    })
    if keep_arrays:
        rec["_arrays"] = {"t": np.arange(m.n) / m.fs_hz + m.t0_s, "acc": m.seat["z"],
                          "weighted": res.weighted, "running": res.running, "f": res.psd.f, "G": res.psd.G}
    return gate(rec, found)


# --- the analyze functions (one file → its record) --------------------------------------------------
def analyze_bag(path: str | Path, *, topic: str | None = None, floor_topic: str | None = None,
                gravity: str | None = None, units: str | None = None, exposure_hours: float | None = None,
                skip: float = 0.0, cfg: Any = None, keep_arrays: bool = False) -> dict[str, Any]:
    """Evaluate one bag: :func:`from_bag` then :func:`evaluate_measurement` (the JSON-able record)."""
    cfg = _cfg(cfg)
    m = from_bag(path, topic=topic, floor_topic=floor_topic, gravity=gravity, units=units, skip=skip, cfg=cfg,
                 exposure_hours=exposure_hours)
    return evaluate_measurement(m, cfg, exposure_hours=exposure_hours, keep_arrays=keep_arrays)


def analyze_csv(path: str | Path, *, exposure_hours: float | None = None, skip: float = 0.0, cfg: Any = None,
                keep_arrays: bool = False, **columns: Any) -> dict[str, Any]:
    """Evaluate one CSV file exactly as a bag of the same samples (``columns``: the keyword arguments of
    :func:`from_csv`: time/seat/floor columns, units, time_unit, gravity, horizontal columns)."""
    cfg = _cfg(cfg)
    m = from_csv(path, skip=skip, cfg=cfg, **columns)
    return evaluate_measurement(m, cfg, exposure_hours=exposure_hours, keep_arrays=keep_arrays)


_CSV_KEYS = ("time_column", "seat_column", "floor_column", "time_unit", "seat_x_column", "seat_y_column",
             "floor_x_column", "floor_y_column")


def analyze_file(path: str | Path, *, topic: str | None = None, floor_topic: str | None = None,
                 gravity: str | None = None, units: str | None = None, **kw: Any) -> dict[str, Any]:
    """:func:`analyze_csv` for a CSV file (by content: :func:`compactor_ros.bag.csvfile.is_csv`), else
    :func:`analyze_bag`. ``kw``: the CSV column options (time_column, seat_column, ...; ignored for a bag
    when None) and exposure_hours, skip, cfg, keep_arrays."""
    from compactor_ros.bag.csvfile import is_csv

    csv_kw = {k: kw.pop(k) for k in _CSV_KEYS if k in kw}
    if is_csv(path):
        return analyze_csv(path, gravity=gravity, units=units, **csv_kw, **kw)
    given = [k for k, v in csv_kw.items() if v is not None]
    if given:
        raise ConfigError(f"{path}: --{given[0].replace('_', '-')} applies to CSV files, and this is a bag")
    return analyze_bag(path, topic=topic, floor_topic=floor_topic, gravity=gravity, units=units, **kw)
