"""Daily vibration exposure from several tasks: A(8) and total VDV per axis, the dominant axis, EU values.

Pure numerics (no file I/O). A day is a list of :class:`Task` (a measurement or a run, with the time the
operator spends on it per day) and :func:`daily_exposure` combines them the way EU 2002/44/EC Annex B and the
HSE whole-body vibration calculator do (docs/exposure.md):

* per axis j ∈ {x, y, z} with the ISO 2631-1 health k factors k = (1.4, 1.4, 1.0) (7.2.3), the task's
  partial exposure ``A_ij(8) = k_j a_wj,i √(T_i / T0)`` and the daily value
  ``A_j(8) = √(Σ_i A_ij(8)²) = k_j √(Σ_i a_wj,i² T_i / T0)``, ``T0 = 8 h``;
* per axis the daily VDV: each task's VDV scaled from its measured duration ``t_i`` to its daily duration by
  the fourth-power rule, ``VDV_ij = k_j VDV_j,i (T_i / t_i)^¼`` (ISO 2631-1 6.3.2, the VDV accumulates as the
  fourth root of the time), then ``VDV_j = (Σ_i VDV_ij⁴)^¼``. A task without a VDV uses the estimated VDV
  ``eVDV = 1.4 a_w T^¼`` (ISO 2631-1 6.3.2 note, BS 6841), marked as estimated;
* the daily exposure is that of the dominant axis (the largest A_j(8), resp. VDV_j; 2002/44/EC Annex B 1),
  compared with the action and limit values, and the time to reach each: for one task alone
  ``T = T0 (EAV / (k a_w))²`` (A(8)) and ``T = t (VDV_EAV / (k VDV))⁴`` (VDV); for the day's mix the common
  factor on every task's duration, ``T_day (EAV / A(8))²`` and ``T_day (VDV_EAV / VDV)⁴``.

The standard numbers: k factors from :data:`compactor_ros.comfort.metrics.K_HEALTH`, T0 from ``T0_S``, the EU
VDV action/limit values 9.1 / 21 m s^-1.75 from ``EU_VDV_ACTION`` / ``EU_VDV_LIMIT``; the A(8) values
0.5 / 1.15 m/s² are the caller's (``comfort.eu_action`` / ``comfort.eu_limit`` of the config).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from compactor_ros.comfort.metrics import EU_VDV_ACTION, EU_VDV_LIMIT, K_HEALTH, T0_S
from compactor_ros.errors import ConfigError

__all__ = ["AXES", "AxisExposure", "DailyExposure", "Task", "daily_exposure", "given_findings",
           "time_to_reach"]

#: Axis names in the order of the k factors (ISO 2631-1 4.1: x fore-aft, y lateral, z vertical).
AXES = ("x", "y", "z")
#: Estimated-VDV factor, eVDV = 1.4 a_w T^¼ (ISO 2631-1 6.3.2).
EVDV_FACTOR = 1.4
#: Label of the exposure method in reports.
METHOD = ("EU 2002/44/EC Annex B / HSE whole-body vibration calculator: A(8) = k sqrt(sum a_w^2 T / 8 h) per "
          "axis; VDV = (sum (k VDV_i (T_i/t_i)^(1/4))^4)^(1/4) per axis; the dominant axis counts")


@dataclass(frozen=True)
class Task:
    """One activity of the day: its frequency-weighted vibration and how long the operator is exposed.

    Attributes
    ----------
    name
        Label (e.g. ``compaction``).
    hours
        Daily exposure to this task [h], > 0.
    a_w
        Frequency-weighted r.m.s. per axis {x, y, z} [m/s²] without k factors (W_d for x, y; W_k for z);
        an axis left out is not measured (counts as 0 and is said in the report).
    vdv
        VDV per axis over the measured duration [m s^-1.75], without k factors; an axis left out uses eVDV.
    measured_s
        Duration over which ``vdv`` was measured [s] (needed for a given VDV; None otherwise).
    source
        Where the numbers come from (a file, "given"), for the report.
    """

    name: str
    hours: float
    a_w: dict[str, float]
    vdv: dict[str, float] = field(default_factory=dict)
    measured_s: float | None = None
    source: str = "given"

    def __post_init__(self) -> None:
        if not (isinstance(self.hours, (int, float)) and math.isfinite(self.hours) and self.hours > 0):
            raise ConfigError(f"task {self.name!r}: daily duration must be > 0 h, got {self.hours!r}")
        if self.hours > 24.0:
            raise ConfigError(f"task {self.name!r}: daily duration {self.hours:g} h exceeds 24 h")
        for what, vals in (("a_w", self.a_w), ("vdv", self.vdv)):
            for ax, v in vals.items():
                if ax not in AXES:
                    raise ConfigError(f"task {self.name!r}: {what} axis {ax!r} is not one of x, y, z")
                if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                    raise ConfigError(f"task {self.name!r}: {what}_{ax} must be a finite value >= 0, "
                                      f"got {v!r}")
        if not self.a_w and not self.vdv:
            raise ConfigError(f"task {self.name!r}: needs an a_w or a VDV of at least one axis")
        if self.vdv and not (self.measured_s is not None and math.isfinite(self.measured_s)
                             and self.measured_s > 0):
            raise ConfigError(f"task {self.name!r}: a VDV needs its measured duration > 0 s "
                              f"(measured_s), got {self.measured_s!r}")


def time_to_reach(value: float, target: float, duration_s: float, power: float) -> float:
    """Exposure time [s] at which a dose ``value`` reached over ``duration_s`` grows to ``target``.

    A(8)-type doses grow as √T (``power`` 2): ``T = duration (target / value)²``; VDV as T^¼ (``power`` 4):
    ``T = duration (target / value)⁴``. ``inf`` for a zero value.
    """
    if value <= 0.0:
        return math.inf
    return duration_s * (target / value) ** power


@dataclass(frozen=True)
class AxisExposure:
    """Daily values of one axis (k factor included)."""

    axis: str
    k: float
    a8: float                   #: A_j(8) [m/s²]
    vdv: float                  #: daily VDV_j [m s^-1.75]
    vdv_estimated: bool         #: at least one task's VDV on this axis is eVDV
    measured: bool              #: at least one task has a_w or VDV on this axis
    partial_a8: dict[str, float]
    partial_vdv: dict[str, float]


@dataclass
class DailyExposure:
    """The day's exposure (:func:`daily_exposure`). ``to_dict()`` is the JSON form."""

    tasks: list[Task]
    axes: dict[str, AxisExposure]
    dominant_a8: str
    dominant_vdv: str
    a8: float
    vdv: float
    eav: float
    elv: float
    vdv_eav: float
    vdv_elv: float
    notes: list[str]

    @property
    def hours(self) -> float:
        """Total daily exposure time [h]."""
        return sum(t.hours for t in self.tasks)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: per task, per axis, the dominant axis, verdicts and times to reach [h]."""
        day_s = self.hours * 3600.0

        def hours_to(value: float, target: float, power: float) -> float | None:
            t = time_to_reach(value, target, day_s, power) / 3600.0
            return t if math.isfinite(t) else None

        tasks = []
        for t in self.tasks:
            row: dict[str, Any] = {"name": t.name, "hours": t.hours, "source": t.source,
                                   "a_w": dict(t.a_w), "vdv": dict(t.vdv), "measured_s": t.measured_s,
                                   "partial_a8": {a: self.axes[a].partial_a8[t.name] for a in AXES},
                                   "partial_vdv": {a: self.axes[a].partial_vdv[t.name] for a in AXES}}
            # this task alone, on the dominant axis of the day: the time to reach each value
            ax = self.axes[self.dominant_a8]
            kaw = ax.k * t.a_w.get(ax.axis, 0.0)
            row["hours_to_a8_action"] = _h(time_to_reach(kaw, self.eav, T0_S, 2.0))
            row["hours_to_a8_limit"] = _h(time_to_reach(kaw, self.elv, T0_S, 2.0))
            axv = self.axes[self.dominant_vdv]
            kv = axv.partial_vdv[t.name]
            row["hours_to_vdv_action"] = _h(time_to_reach(kv, self.vdv_eav, t.hours * 3600.0, 4.0))
            row["hours_to_vdv_limit"] = _h(time_to_reach(kv, self.vdv_elv, t.hours * 3600.0, 4.0))
            tasks.append(row)
        return {
            "method": METHOD,
            "k_health": list(K_HEALTH),
            "hours": self.hours,
            "tasks": tasks,
            "axes": {a: {"k": e.k, "a8": e.a8, "vdv": e.vdv, "vdv_estimated": e.vdv_estimated,
                         "measured": e.measured} for a, e in self.axes.items()},
            "dominant_axis_a8": self.dominant_a8,
            "dominant_axis_vdv": self.dominant_vdv,
            "a8": self.a8,
            "vdv": self.vdv,
            "eu_values": {"a8_action": self.eav, "a8_limit": self.elv, "vdv_action": self.vdv_eav,
                          "vdv_limit": self.vdv_elv},
            "eu_action_exceeded": bool(self.a8 > self.eav),
            "eu_limit_exceeded": bool(self.a8 > self.elv),
            "eu_vdv_action_exceeded": bool(self.vdv > self.vdv_eav),
            "eu_vdv_limit_exceeded": bool(self.vdv > self.vdv_elv),
            "hours_to_a8_action": hours_to(self.a8, self.eav, 2.0),
            "hours_to_a8_limit": hours_to(self.a8, self.elv, 2.0),
            "hours_to_vdv_action": hours_to(self.vdv, self.vdv_eav, 4.0),
            "hours_to_vdv_limit": hours_to(self.vdv, self.vdv_elv, 4.0),
            "times_note": "day: the same mix of tasks, every duration scaled by one factor; task: that task "
                          "alone on the day's dominant axis",
            "notes": list(self.notes),
        }


def _h(t_s: float) -> float | None:
    return t_s / 3600.0 if math.isfinite(t_s) else None


def given_findings(task: Task, tau_s: float = 1.0) -> list[Any]:
    """The checks a task of given values gets in place of a record's (docs/validity.md): VALUE_IMPLAUSIBLE
    for an a_w beyond seated whole-body vibration, RECORD_TOO_SHORT for a VDV measured over fewer than
    MIN_RECORD_TAUS running-r.m.s. windows of ``tau_s`` (scaled to the day by the fourth-power rule)."""
    from compactor_ros.comfort.checks import MIN_RECORD_TAUS, level_findings
    from compactor_ros.validity import finding

    out: list[Any] = []
    for ax, aw in sorted(task.a_w.items()):
        out += level_findings(aw, source=f"{task.name}: given a_w{ax}", hint="give aw= in m/s², r.m.s.")
    need = MIN_RECORD_TAUS * tau_s
    if task.vdv and task.measured_s is not None and task.measured_s < need:
        out.append(finding(
            "RECORD_TOO_SHORT",
            f"{task.name}: VDV measured over {task.measured_s:.4g} s < {need:g} s ({MIN_RECORD_TAUS:g} x tau "
            f"= {tau_s:g} s), scaled to {task.hours:g} h by the fourth-power rule: no verdict",
            value=task.measured_s, limit=need, unit="s", source=task.name,
            clause="ISO 2631-1 6.3.3; product rule"))
    return out


def daily_exposure(tasks: Sequence[Task], *, eav: float, elv: float, vdv_eav: float = EU_VDV_ACTION,
                   vdv_elv: float = EU_VDV_LIMIT, k: Sequence[float] = K_HEALTH) -> DailyExposure:
    """Combine the tasks of a day into A(8) and VDV per axis and of the dominant axis (module docstring).

    Parameters
    ----------
    tasks
        The day's tasks (names unique).
    eav, elv
        A(8) exposure action and limit values [m/s²] (EU 2002/44/EC art. 3: 0.5, 1.15).
    vdv_eav, vdv_elv
        VDV action and limit values [m s^-1.75] (art. 3: 9.1, 21).
    k
        k factors (x, y, z), default the health factors of ISO 2631-1 7.2.3.

    Raises
    ------
    ConfigError
        No task, a repeated name, more than 24 h in all, a VDV without its measured duration.
    """
    tasks = list(tasks)
    if not tasks:
        raise ConfigError("exposure: no task given")
    names = [t.name for t in tasks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"exposure: task name {dup[0]!r} given twice")
    total_h = sum(t.hours for t in tasks)
    if total_h > 24.0 + 1e-9:
        raise ConfigError(f"exposure: the tasks add up to {total_h:g} h, more than a day")
    notes: list[str] = []
    axes: dict[str, AxisExposure] = {}
    for j, ax in enumerate(AXES):
        kj = float(k[j])
        pa8: dict[str, float] = {}
        pvdv: dict[str, float] = {}
        estimated = False
        measured = False
        for t in tasks:
            T = t.hours * 3600.0
            aw = t.a_w.get(ax)
            pa8[t.name] = kj * aw * math.sqrt(T / T0_S) if aw is not None else 0.0
            if ax in t.vdv:
                # fourth-power rule: VDV over the measured t scaled to the daily T
                pvdv[t.name] = kj * t.vdv[ax] * (T / float(t.measured_s)) ** 0.25  # type: ignore[arg-type]
                measured = True
            elif aw is not None:
                pvdv[t.name] = kj * EVDV_FACTOR * aw * T**0.25
                estimated = True
            else:
                pvdv[t.name] = 0.0
            measured = measured or aw is not None
        a8 = math.sqrt(sum(v * v for v in pa8.values()))
        vdv = sum(v**4 for v in pvdv.values()) ** 0.25
        axes[ax] = AxisExposure(ax, kj, a8, vdv, estimated, measured, pa8, pvdv)
        missing = [t.name for t in tasks if ax not in t.a_w and ax not in t.vdv]
        if measured and missing:
            notes.append(f"axis {ax}: not given for task(s) {', '.join(missing)} (counted as 0)")
        if not measured:
            notes.append(f"axis {ax}: no task gives it (counted as 0; a record of all three axes is "
                         "needed for the dominant axis)")
        elif estimated:
            notes.append(f"axis {ax}: VDV of task(s) "
                         + ", ".join(t.name for t in tasks if ax not in t.vdv and ax in t.a_w)
                         + " estimated as eVDV = 1.4 a_w T^(1/4)")
    tie_order = ("z", "x", "y")  # equal values: the vertical axis is named
    dom_a8 = max(tie_order, key=lambda a: axes[a].a8)
    dom_vdv = max(tie_order, key=lambda a: axes[a].vdv)
    return DailyExposure(tasks=tasks, axes=axes, dominant_a8=dom_a8, dominant_vdv=dom_vdv,
                         a8=axes[dom_a8].a8, vdv=axes[dom_vdv].vdv, eav=float(eav), elv=float(elv),
                         vdv_eav=float(vdv_eav), vdv_elv=float(vdv_elv), notes=notes)
