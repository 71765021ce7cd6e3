"""Measured data that is not a bag: a plain CSV of time and accelerations, read into the bag readers' series.

A data logger's export is a header row, then one row per sample: a time column in seconds (any origin, any
rate; jitter and gaps allowed) and acceleration columns in m/s², with or without gravity. :func:`read_csv`
returns the same :class:`~compactor_ros.bag.reader.ImuSeries` the bag reader gives for a seat (and optional
cab-floor) IMU topic, in the same convention (REP-145: ``az`` includes +g, so a column with gravity removed
gets g added), so ``compactor analyze`` and ``compactor calibrate`` evaluate both with one code path: the
same uniform grid, resampling and gap report (:meth:`ImuSeries.uniform`), the same gravity subtraction.

Format rules (docs/comfort.md, "Your own data: CSV"):

- Delimiter: comma, semicolon, tab or whitespace, taken from the header row; with ``;`` a decimal comma
  (``0,25``) is accepted. Blank lines and lines starting with ``#`` are skipped; surrounding quotes are
  removed.
- The first remaining row is the header: column names, at least one not a number (a file that starts with
  numbers has no header and is refused).
- Time [s] must increase strictly from row to row (a logger's stamps; a repeated or earlier time is an error
  naming the line); it is stored as integer nanoseconds like a bag's ``header.stamp``.
- Columns are chosen by name (exact, else case-insensitive, with or without the unit); the seat column is
  detected when the choice is unambiguous (two columns; one name containing ``seat``, or the one of several
  whose axis is z: ``Seat Z``, ``seat_z``), the floor column when one name contains ``floor`` (otherwise
  none); horizontal seat (and floor) columns by their x / y axis the same way, or by option.
- Units, as loggers write them in the header (``Time [ms]``, ``Seat Z [g]``, ``floor (m/s^2)``) or in a
  second header row of units only: time ``s``, ``ms``, ``us``/``µs``, ``ns``; acceleration ``g``,
  ``m/s2``/``m/s^2``/``m/s²``, ``mm/s2``; a time column's unit also as its name's last token (``time_ms``,
  checked like an assumed one); or stated by ``time_unit`` / ``units`` (an option that contradicts a
  bracketed header unit is an error). ISO 8601 date-times in the time column are read as such (µs). No
  unit: seconds and m/s², checked against the numbers: a time step that makes a record of under 10 Hz is
  refused with the unit it more likely is (TIME_UNIT), a mean near 1 in "m/s²" is refused as a record in g
  (ACC_UNIT).
- Gravity: ``included`` | ``removed``, or detected from the seat column's mean in m/s² (within 15 % of g of
  g: included; within 5 % of g of 0: removed; anything else is refused: wrong unit or axis). A stated
  choice the mean contradicts (≈ g "removed", ≈ 0 "included") is refused (GRAVITY_STATE).

Every failure is a :class:`~compactor_ros.errors.BagError` (a unit or gravity contradiction: a
:class:`~compactor_ros.validity.ValidityError` with its code) with one line naming the file, and the line and
column where it applies. Pure: numpy and the standard library, no rclpy.
"""

from __future__ import annotations

import csv
import datetime
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from compactor_ros.bag.series import ImuSeries  # not bag.reader: a CSV needs no rosbags
from compactor_ros.errors import BagError
from compactor_ros.validity import ValidityError

__all__ = [
    "ACC_UNITS",
    "GRAVITY_CHOICES",
    "GRAVITY_TOL",
    "GRAVITY_TOL_REMOVED",
    "TIME_UNITS",
    "CsvRecord",
    "detect_gravity",
    "is_csv",
    "read_csv",
]

#: Values of ``--gravity`` (``None`` = detect from the mean).
GRAVITY_CHOICES = ("included", "removed")
#: Gravity detection: the seat column's mean within GRAVITY_TOL·g of g (included: sensor tilt and offset
#: leave room) or within GRAVITY_TOL_REMOVED·g of 0 (removed: a seat's mean acceleration is 0, so a mean
#: near 1 is more likely a record in units of g than in m/s²).
GRAVITY_TOL = 0.15
GRAVITY_TOL_REMOVED = 0.05
#: Time units a header or ``--time-unit`` may name → seconds per unit.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: Acceleration units → m/s² per unit (``g`` is the configuration's gravity, filled in at read time).
ACC_UNITS = {"m/s2": 1.0, "mm/s2": 1e-3, "g": math.nan}
_UNIT_ALIASES = {"sec": "s", "secs": "s", "second": "s", "seconds": "s", "msec": "ms", "µs": "us",
                 "μs": "us", "usec": "us", "nsec": "ns", "m/s^2": "m/s2", "m/s²": "m/s2", "ms-2": "m/s2",
                 "ms^-2": "m/s2", "m/s/s": "m/s2", "mm/s^2": "mm/s2", "mm/s²": "mm/s2", "mms-2": "mm/s2",
                 "gn": "g", "g0": "g"}
#: A time column without a stated unit whose step gives a record slower than this is not in seconds [Hz].
TIME_MIN_PLAUSIBLE_HZ = 10.0
#: ... and one faster than this is not in the unit it was said to be in [Hz].
TIME_MAX_PLAUSIBLE_HZ = 1e6
#: A mean within this of 1 in a column read as m/s² is a record in g with gravity included.
G_UNIT_TOL = 0.15
_UNIT_RE = re.compile(r"^(.*?)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*$")
#: A time column's unit as the last token of its name (``time_ms``, ``t-us``, ``Timestamp ns``).
_TIME_SUFFIX = re.compile(r"[_\s.-](s|sec|secs|ms|msec|us|usec|µs|μs|ns|nsec)$", re.IGNORECASE)
_AXIS_PREFIXES = ("", "a", "acc", "accel", "seat", "floor", "cab", "cabfloor")
#: Leading bytes of the storage files a bag can be (MCAP, sqlite3, zstd): such a file is never a CSV.
_BINARY_MAGIC = (b"\x89MCAP", b"SQLite format 3\x00", b"\x28\xb5\x2f\xfd")
_SNIFF_BYTES = 4096
#: Names of a bag's storage files: read as a bag whatever they contain.
_BAG_SUFFIXES = (".mcap", ".db3", ".mcap.zstd", ".db3.zstd")
#: Names of a CSV: read as a CSV when the content is text (even an empty or malformed one).
_CSV_SUFFIXES = (".csv", ".tsv")
_NUM = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.IGNORECASE)


@dataclass
class CsvRecord:
    """What :func:`read_csv` read: the series (bag-reader form) and the choices it made, to be reported."""

    path: str
    columns: list[str]
    delimiter: str
    time_column: str
    seat_column: str
    floor_column: str | None
    gravity: str                 #: 'included' | 'removed': how the file gives the accelerations
    gravity_detected: bool       #: True when ``gravity`` was detected from the mean, not given
    seat_mean: float             #: mean of the seat column as in the file [m/s²]
    seat: ImuSeries              #: REP-145 convention (az includes +g), like a bag's seat IMU
    floor: ImuSeries | None
    rows: int
    notes: list[str] = field(default_factory=list)   #: what was detected, one sentence each
    #: unit of each column used and where it came from: {column: (unit, 'header' | 'option' | 'assumed')}
    units: dict[str, tuple[str, str]] = field(default_factory=dict)
    #: the seat's (and floor's) horizontal columns used: {'x': name, 'y': name}
    seat_axes: dict[str, str] = field(default_factory=dict)
    floor_axes: dict[str, str] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        """JSON-able description of the source (columns, units, gravity, what was detected)."""
        return {"format": "csv", "columns": list(self.columns), "time_column": self.time_column,
                "seat_column": self.seat_column, "floor_column": self.floor_column,
                "seat_axes": {"z": self.seat_column, **self.seat_axes},
                "floor_axes": ({"z": self.floor_column, **self.floor_axes} if self.floor_column else {}),
                "units": {k: {"unit": u, "from": w} for k, (u, w) in self.units.items()},
                "gravity_in_file": self.gravity, "gravity_detected": self.gravity_detected,
                "seat_column_mean": self.seat_mean, "rows": self.rows, "notes": list(self.notes)}


def is_csv(path: str | Path) -> bool:
    """True when ``path`` is a regular file whose content is text rows (not a bag's MCAP/sqlite3/zstd).

    Decided by content, not only by the name: a ``.csv`` that is really an MCAP file is a bag, a ``.txt``
    or ``.log`` export of rows is a CSV; a file named ``.mcap`` / ``.db3`` is always a bag.
    """
    p = Path(path)
    if not p.is_file() or p.name.lower().endswith(_BAG_SUFFIXES):
        return False  # a bag directory, or a file named as a bag's storage (its reader says what is wrong)
    named = p.name.lower().endswith(_CSV_SUFFIXES)
    try:
        with p.open("rb") as fh:
            head = fh.read(_SNIFF_BYTES)
    except OSError:
        return False
    if any(head.startswith(m) for m in _BINARY_MAGIC) or b"\x00" in head:
        return False
    if named:
        return True  # text named .csv / .tsv: its reader says what is wrong with it
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not just a multi-byte character cut at the sniff boundary
            return False
        text = head[: exc.start].decode("utf-8")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return bool(lines) and any(d in lines[0] for d in (",", ";", "\t", " "))


def detect_gravity(mean: float, g: float) -> str | None:
    """'included' when ``mean`` is within GRAVITY_TOL·g of g, 'removed' when within GRAVITY_TOL_REMOVED·g
    of 0, else None."""
    if abs(mean - g) <= GRAVITY_TOL * g:
        return "included"
    if abs(mean) <= GRAVITY_TOL_REMOVED * g:
        return "removed"
    return None


def _delimiter(header: str) -> str | None:
    for d in (",", ";", "\t"):
        if d in header:
            return d
    return None  # whitespace


def _split(line: str, delim: str | None) -> list[str]:
    if delim is None:
        return line.split()
    return [s.strip() for s in next(csv.reader([line], delimiter=delim))]


def _pick(path: str, names: list[str], want: str, option: str) -> int:
    """Index of column ``want`` (exact, else case-insensitive, else its name without the unit);
    BagError naming the available columns."""
    if want in names:
        return names.index(want)
    low = [n.lower() for n in names]
    if low.count(want.lower()) == 1:
        return low.index(want.lower())
    base = [split_unit(n)[0].lower() for n in names]
    if base.count(want.lower()) == 1:
        return base.index(want.lower())
    raise BagError(f"{path}: {option} {want!r}: no such column; columns: {', '.join(names)}")


def _norm_unit(unit: str) -> str:
    """A unit as written (``m/s^2``, ``m/s ** 2``, ``µs``, ``G``) in the tables' spelling (``m/s2``, ``us``,
    ``g``); '' stays ''."""
    u = unit.strip().replace(" ", "").replace("**", "^")
    return _UNIT_ALIASES.get(u.lower() if u != "G" else "g", u.lower()) if u else ""


def split_unit(name: str) -> tuple[str, str | None]:
    """``'Seat Z [m/s2]'`` → ``('Seat Z', 'm/s2')``: the unit in brackets or parentheses at the end of a
    column name, normalised (``m/s^2``, ``m/s²`` → ``m/s2``; ``µs`` → ``us``), or None."""
    m = _UNIT_RE.match(name)
    if not m:
        return name, None
    return m.group(1), _norm_unit(m.group(2)) or None


def axis_of(name: str) -> str | None:
    """The axis a column name says (``Seat Z [g]``, ``seat_z``, ``az_floor``, ``SeatX``): 'x' | 'y' | 'z',
    or None."""
    tokens = [t for t in re.split(r"[^0-9a-z]+", split_unit(name)[0].lower()) if t]
    found = {t[-1] for t in tokens if t[-1:] in ("x", "y", "z") and t[:-1] in _AXIS_PREFIXES}
    return found.pop() if len(found) == 1 else None


def _read_lines(path: str) -> list[tuple[int, str]]:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise BagError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise BagError(f"{path}: is a directory, not a CSV file") from None
    except UnicodeDecodeError:
        raise BagError(f"{path}: not a text (UTF-8) CSV file") from None
    except OSError as exc:
        raise BagError(f"{path}: cannot read ({exc.strerror})") from None
    return [(i, ln) for i, ln in enumerate(text.splitlines(), start=1)
            if ln.strip() and not ln.lstrip().startswith("#")]


def _number(s: str, decimal_comma: bool) -> float:
    return float(s.replace(",", ".") if decimal_comma else s)


def _series(path: str, name: str, stamp_ns: np.ndarray, az: np.ndarray, ax: np.ndarray,
            ay: np.ndarray) -> ImuSeries:
    """A bag reader's IMU series of CSV columns (``az`` already in the REP-145 convention)."""
    s0 = int(stamp_ns[0])
    t = (stamp_ns - s0) * 1e-9
    return ImuSeries(path=path, topic=name, frame_id="", stamp0_ns=s0, t=t, ax=np.array(ax, float),
                     ay=np.array(ay, float), az=az, log_time=t.copy(), publish_time=t.copy(),
                     count=int(az.size), out_of_order=0, duplicates=0, warnings=[], bag_topics={})


def _parse_fast(rows: list[tuple[int, str]], delim: str | None, usecols: list[int]
                ) -> list[np.ndarray] | None:
    """numpy's parser for well-formed files (C speed); None when any row is not (then row by row)."""
    try:
        with np.errstate(all="ignore"):
            arr = np.loadtxt([ln for _, ln in rows], delimiter=delim, usecols=usecols, quotechar='"',
                             ndmin=2, dtype=float, encoding=None)
    except (ValueError, IndexError):
        return None
    if arr.shape[0] != len(rows) or not np.all(np.isfinite(arr)):
        return None
    return [arr[:, c].copy() for c in range(arr.shape[1])]


def _parse_rows(path: str, rows: list[tuple[int, str]], delim: str | None, want: list[tuple[int, str]],
                ncol: int, names: list[str], decimal_comma: bool) -> list[np.ndarray]:
    """Row-by-row parse with the line and column of the first bad value in the error."""
    cols = [np.empty(len(rows)) for _ in want]
    for r, (lineno, line) in enumerate(rows):
        parts = _split(line, delim)
        if len(parts) < ncol:
            raise BagError(f"{path}:{lineno}: {len(parts)} field(s); column {names[ncol - 1]!r} is field "
                           f"{ncol}")
        for c, (j, name) in enumerate(want):
            s = parts[j].strip().strip('"')
            try:
                v = _number(s, decimal_comma)
            except ValueError:
                shown = s if len(s) <= 30 else s[:27] + "..."
                raise BagError(f"{path}:{lineno}: column {name!r}: {shown!r} is not a number") from None
            if not math.isfinite(v):
                raise BagError(f"{path}:{lineno}: column {name!r}: {s!r} is not a finite number")
            cols[c][r] = v
    return cols


def _header(path: str, lines: list[tuple[int, str]]) -> tuple[str | None, list[str]]:
    """The header row: (delimiter, column names); BagError when it is missing, one column, or names are
    empty or repeated."""
    if not lines:
        raise BagError(f"{path}: empty CSV file (no header row, no data)")
    head_no, head = lines[0]
    delim = _delimiter(head)
    names = [n.strip().strip('"').strip("'").strip() for n in _split(head, delim)]
    if all(_NUM.match(n) for n in names):
        raise BagError(f"{path}:{head_no}: no header row: the first row is numbers ({head.strip()[:40]}); "
                       "add a header naming the columns, e.g. 't,seat_z'")
    if len(names) < 2:
        raise BagError(f"{path}:{head_no}: one column ({names[0]!r}); need a time column and a seat "
                       "acceleration column (delimiter comma, semicolon, tab or spaces)")
    for i, n in enumerate(names):
        if not n:
            raise BagError(f"{path}:{head_no}: column {i + 1} has no name")
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise BagError(f"{path}:{head_no}: column name {dupes[0]!r} appears twice")
    return delim, names


def _units_row(lines: list[tuple[int, str]], delim: str | None, names: list[str]) -> list[str] | None:
    """A second header row of units (``s, m/s^2, g`` under the names, as many loggers export): every field
    a known unit, in brackets or bare, or empty, and at least one given; None when the row is not one."""
    if len(lines) < 2:
        return None
    cells = [c.strip().strip('"').strip("'").strip() for c in _split(lines[1][1], delim)]
    if len(cells) != len(names) or not any(cells):
        return None
    units = []
    for c in cells:
        u = _norm_unit(c[1:-1] if c[:1] in "[(" and c[-1:] in "])" else c)
        if u and u not in TIME_UNITS and u not in ACC_UNITS:
            return None
        units.append(u)
    return units


def _with_units(names: list[str], units: list[str]) -> list[str]:
    """Each name with the units row's unit appended (``Seat Z`` + ``g`` → ``Seat Z [g]``); a name that names
    a unit of its own keeps it (a contradiction is left to the unit check, which names it)."""
    return [n if not u or split_unit(n)[1] is not None else f"{n} [{u}]" for n, u in zip(names, units,
                                                                                          strict=True)]


def _detect(names: list[str], pool: list[int], axis: str, allow_plain: bool) -> list[int]:
    """Columns of ``pool`` whose name says ``axis`` (or, with ``allow_plain``, no axis when none says it)."""
    on = [i for i in pool if axis_of(names[i]) == axis]
    if on or not allow_plain:
        return on
    return [i for i in pool if axis_of(names[i]) is None]


def _columns(path: str, names: list[str], given: dict[str, str | None], need_floor: bool,
             notes: list[str]) -> dict[str, int | None]:
    """Indices of the time column ``t``, the seat ``z`` (and ``x``, ``y``) and floor ``fz`` (``fx``, ``fy``)
    columns: given by name (``given``: role → name) or detected (module docstring); each detection is
    appended to ``notes``."""
    it = _pick(path, names, given["t"], "--time-column") if given["t"] else 0
    rest = [i for i in range(len(names)) if i != it]
    seatish = [i for i in rest if "seat" in names[i].lower()]
    floorish = [i for i in rest if "floor" in names[i].lower()]
    out: dict[str, int | None] = {"t": it}
    if given["z"]:
        out["z"] = _pick(path, names, given["z"], "--seat-column")
    else:
        cand = rest if len(rest) == 1 else _detect(names, seatish, "z", True)
        if len(cand) != 1:
            raise BagError(f"{path}: which column is the seat acceleration? give --seat-column NAME "
                           f"(columns: {', '.join(names)})")
        out["z"] = cand[0]
        notes.append(f"seat column {names[cand[0]]!r} (detected; --seat-column to choose)")
    if given["fz"]:
        out["fz"] = _pick(path, names, given["fz"], "--floor-column")
    else:
        cand = _detect(names, [i for i in floorish if i != out["z"]], "z", True)
        out["fz"] = cand[0] if len(cand) == 1 else None
        if out["fz"] is not None:
            notes.append(f"floor column {names[cand[0]]!r} (detected; --floor-column to choose)")
    for role, pool, what in (("x", seatish, "seat"), ("y", seatish, "seat"), ("fx", floorish, "floor"),
                             ("fy", floorish, "floor")):
        option = f"--{what}-{role[-1]}-column"
        if given[role]:
            out[role] = _pick(path, names, str(given[role]), option)
            continue
        if what == "floor" and out["fz"] is None:
            out[role] = None
            continue
        cand = _detect(names, pool, role[-1], False)
        out[role] = cand[0] if len(cand) == 1 else None
        if out[role] is not None:
            notes.append(f"{what} {role[-1]} column {names[cand[0]]!r} (detected; {option} to choose)")
    used: dict[int, str] = {}
    label = {"t": "time", "z": "seat", "fz": "floor", "x": "seat x", "y": "seat y", "fx": "floor x",
             "fy": "floor y"}
    for role, j in out.items():
        if j is None:
            continue
        if j in used:
            raise BagError(f"{path}: column {names[j]!r} is both the {used[j]} and the {label[role]} column")
        used[j] = label[role]
    if need_floor and out["fz"] is None:
        raise BagError(f"{path}: no floor column: give --floor-column NAME (columns: {', '.join(names)})")
    return out


def _unit(path: str, name: str, option: str | None, option_name: str, table: dict[str, float],
          default: str, kind: str) -> tuple[str, str]:
    """(unit, 'header' | 'option' | 'assumed') of a column: its header unit, else the option, else the
    default; an option that contradicts the header, or a unit of another kind, is a BagError."""
    _, head = split_unit(name)
    source = "header"
    if head is None and kind == "time":  # time_ms, t_us, timestamp_ns: a unit as the name's last token
        m = _TIME_SUFFIX.search(name)
        head = _norm_unit(m.group(1)) if m else None
        source = "name"  # weaker than a bracketed unit: still checked against the numbers
    opt = _UNIT_ALIASES.get(option, option) if option else None
    if opt is not None and opt not in table:
        raise BagError(f"{option_name}: {option!r} is not a {kind} unit ({', '.join(table)})")
    if head is not None and head not in table:
        raise BagError(f"{path}: column {name!r}: unit {head!r} is not a {kind} unit "
                       f"({', '.join(table)}); rename the column or choose another one")
    if head is not None and opt is not None and head != opt and source == "header":
        raise BagError(f"{path}: {option_name} {option} contradicts column {name!r}, whose header says "
                       f"{head}")
    if head is not None and opt is not None:
        return opt, "option"  # confirms the name's unit, or corrects it (a name is no bracketed unit)
    if head is not None:
        return head, source
    if opt is not None:
        return opt, "option"
    return default, "assumed"


def _check_time_unit(path: str, name: str, t_s: np.ndarray, unit: str, how: str) -> None:
    """A time step that makes an implausible sample rate is not in the unit it was read in (TIME_UNIT)."""
    dt = np.diff(t_s)
    dt = dt[dt > 0]
    if dt.size == 0:
        return
    fs = 1.0 / float(np.median(dt))
    if how in ("assumed", "name") and fs < TIME_MIN_PLAUSIBLE_HZ:
        read = "seconds" if unit == "s" else unit
        for cand in ("ms", "us", "ns"):
            f2 = fs * TIME_UNITS[unit] / TIME_UNITS[cand]  # the same numbers read in cand
            if TIME_UNITS[cand] < TIME_UNITS[unit] and TIME_MIN_PLAUSIBLE_HZ <= f2 <= TIME_MAX_PLAUSIBLE_HZ:
                raise ValidityError(
                    "TIME_UNIT",
                    f"{path}: column {name!r}: a median time step of {1 / fs / TIME_UNITS[unit]:.6g} read "
                    f"as {read} makes a {fs:.3g} Hz record (no vibration logger samples below "
                    f"{TIME_MIN_PLAUSIBLE_HZ:g} Hz); in {cand} it is {f2:.6g} Hz: give --time-unit {cand} "
                    f"(or name the unit in the header, '{split_unit(name)[0]} [{cand}]'); --time-unit {unit} "
                    "to insist")
    if fs > TIME_MAX_PLAUSIBLE_HZ:
        raise ValidityError(
            "TIME_UNIT",
            f"{path}: column {name!r}: time in {unit} ({how}) makes a {fs:.3g} Hz record (above "
            f"{TIME_MAX_PLAUSIBLE_HZ:.0e} Hz): the time is not in {unit}; state its unit with --time-unit "
            "or in the header")


def _datetime(s: str) -> datetime.datetime | None:
    """An ISO 8601 date and time (``2026-12-01T08:00:00.125``, ``2026-12-01 08:00:00,125Z``), or None."""
    s = s.strip().strip('"')
    if len(s) < 16 or not s[:4].isdigit() or s[4:5] != "-":
        return None
    try:
        return datetime.datetime.fromisoformat(s.replace(",", ".") if s.count(",") == 1 else s)
    except ValueError:
        return None


def _datetime_ns(path: str, rows: list[tuple[int, str]], delim: str | None, j: int, name: str) -> np.ndarray:
    """A time column of ISO 8601 date-times as integer nanoseconds from the first (microsecond
    resolution: ``datetime``'s); a row that is not one, or that mixes time zones, is a BagError."""
    first = None
    out = np.empty(len(rows), dtype=np.int64)
    us = datetime.timedelta(microseconds=1)
    for r, (lineno, line) in enumerate(rows):
        parts = _split(line, delim)
        v = _datetime(parts[j]) if j < len(parts) else None
        if v is None:
            raise BagError(f"{path}:{lineno}: column {name!r}: {parts[j] if j < len(parts) else ''!r} is not "
                           "an ISO 8601 date and time like the first row's")
        if first is None:
            first = v
        try:
            out[r] = ((v - first) // us) * 1000
        except TypeError:
            raise BagError(f"{path}:{lineno}: column {name!r}: time zone given in some rows, not in others") \
                from None
    return out


def _stamps_ns(path: str, rows: list[tuple[int, str]], name: str, t: np.ndarray) -> np.ndarray:
    """Time [s] as integer nanoseconds (a bag's header.stamp); BagError naming the first row whose time
    does not increase."""
    t_ns = np.rint(t * 1e9).astype(np.int64)
    back = np.flatnonzero(np.diff(t_ns) <= 0)
    if back.size:
        r = int(back[0]) + 1
        raise BagError(f"{path}:{rows[r][0]}: column {name!r}: time {float(t[r]):.9g} s is not "
                       f"after the previous row's {float(t[r - 1]):.9g} s (time must increase)")
    return t_ns


def _resolve_gravity(path: str, name: str, mean: float, gravity: str | None, g: float,
                     unit: tuple[str, str], notes: list[str]) -> str:
    """``gravity`` as given, else detected from the column's mean [m/s², after its unit]; a note says
    what was detected. Refused (ValidityError): a mean that says the unit is wrong (≈ 1 in m/s²: a record
    in g, ACC_UNIT; ≈ g² in a g column), a stated gravity the mean contradicts (GRAVITY_STATE), or, not
    stated, a mean that is neither ≈ g nor ≈ 0."""
    u, how = unit
    said = f"--units {u}" if how == "option" else (f"the header's [{u}]" if how == "header" else
                                                    "assumed m/s²")
    near_g, near_0 = abs(mean - g) <= GRAVITY_TOL * g, abs(mean) <= GRAVITY_TOL_REMOVED * g
    if u == "m/s2" and abs(mean - 1.0) <= G_UNIT_TOL:
        fix = "--units g" + (" --gravity included" if gravity == "removed" else "")
        raise ValidityError(
            "ACC_UNIT",
            f"{path}: column {name!r}: mean {mean:.4g} with {said}"
            + (f" and --gravity {gravity}" if gravity else "")
            + ": no seat averages ~1 m/s² — a record in g with gravity included; give " + fix
            + f" (or name the unit in the header, '{split_unit(name)[0]} [g]')")
    if u == "g" and abs(mean / g - g) <= GRAVITY_TOL * g:
        raise ValidityError(
            "ACC_UNIT",
            f"{path}: column {name!r}: mean {mean / g:.4g} g with {said}: ≈ {g:g}, so the values are in "
            "m/s², not g; give --units m/s2 (or fix the header)")
    if gravity == "removed" and near_g:
        raise ValidityError(
            "GRAVITY_STATE",
            f"{path}: column {name!r}: mean {mean:.4g} m/s² ≈ g with --gravity removed: gravity is in the "
            "values; give --gravity included (or leave it out to detect it)")
    if gravity == "included" and near_0:
        raise ValidityError(
            "GRAVITY_STATE",
            f"{path}: column {name!r}: mean {mean:.4g} m/s² ≈ 0 with --gravity included: gravity is not in "
            "the values; give --gravity removed (or leave it out to detect it)")
    if gravity is not None:
        return gravity
    found = detect_gravity(mean, g)
    if found is None:
        raise ValidityError(
            "ACC_UNIT",
            f"{path}: column {name!r}: mean {mean:.4g} m/s² ({said}) is neither ≈ g = {g:g} nor ≈ 0: "
            "values must be vertical acceleration (a record in g? --units g; another axis? choose the "
            "column); give --gravity included|removed to use them as they are")
    notes.append(f"gravity {found} in the file (detected: column {name!r} mean {mean:.4g} m/s², "
                 f"{'≈ g' if found == 'included' else '≈ 0'}; --gravity to state it)")
    return found


def read_csv(path: str | Path, *, time_column: str | None = None, seat_column: str | None = None,
             floor_column: str | None = None, gravity: str | None = None, g: float = 9.81,
             need_floor: bool = False, units: str | None = None, time_unit: str | None = None,
             seat_x_column: str | None = None, seat_y_column: str | None = None,
             floor_x_column: str | None = None, floor_y_column: str | None = None) -> CsvRecord:
    """Read a CSV of time and accelerations into the bag readers' IMU series (in s and m/s²).

    Parameters
    ----------
    path
        The CSV file (module docstring: delimiters, header, comments, units).
    time_column
        Name of the time column; None: the first column.
    seat_column
        Name of the vertical seat acceleration column; None: detected (the other column of a two-column
        file, else the one name containing ``seat`` — of several, the one whose axis is z), else a
        BagError listing the columns.
    floor_column
        Name of the cab-floor vertical acceleration column (for SEAT and system identification); None: the
        one name containing ``floor`` (of several, the z one) if there is exactly one, else no floor.
    gravity
        'included' (values read z̈ + g, as an IMU) or 'removed' (z̈); None: detected from the seat mean.
    g
        Gravity [m/s²]: detection, the g unit, and to put 'removed' columns in the REP-145 convention.
    need_floor
        A floor column is required (system identification): none found is a BagError.
    units, time_unit
        The acceleration unit (``g``, ``m/s2``, ``mm/s2``) and the time unit (``s``, ``ms``, ``us``,
        ``ns``) of columns whose header names none (one that names another is a BagError).
    seat_x_column, seat_y_column, floor_x_column, floor_y_column
        Horizontal columns (W_d for the seat); None: the one seat (floor) column whose axis is x (y).

    Returns
    -------
    CsvRecord
        ``seat`` (and ``floor``) as :class:`ImuSeries` in m/s² with ``az`` including +g, ``ax``/``ay``
        the horizontal columns (zeros where there are none); the detected choices in ``notes``.
    """
    path = str(path)
    if gravity is not None and gravity not in GRAVITY_CHOICES:
        raise BagError(f"--gravity: {gravity!r} is not one of {', '.join(GRAVITY_CHOICES)}")
    lines = _read_lines(path)
    delim, names = _header(path, lines)
    notes: list[str] = []
    units_row = _units_row(lines, delim, names)
    if units_row is not None:  # a second header row of units: the names take them, the row is not data
        names = _with_units(names, units_row)
        notes.append(f"units from the header's second row (line {lines[1][0]})")
        lines = [lines[0], *lines[2:]]
    given = {"t": time_column, "z": seat_column, "fz": floor_column, "x": seat_x_column, "y": seat_y_column,
             "fx": floor_x_column, "fy": floor_y_column}
    idx = _columns(path, names, given, need_floor, notes)
    roles = [r for r in ("t", "z", "fz", "x", "y", "fx", "fy") if idx[r] is not None]
    decimal_comma = delim == ";"
    n = len(lines) - 1
    if n < 2:
        raise BagError(f"{path}: {n} data row(s); need at least 2")
    name = {r: names[int(idx[r])] for r in roles}  # type: ignore[arg-type]
    first = _split(lines[1][1], delim)
    dated = int(idx["t"]) < len(first) and _datetime(first[int(idx["t"])]) is not None  # type: ignore[arg-type]
    if dated:  # date-times (a logger's wall clock): parsed apart, the other columns as numbers
        if time_unit is not None:
            raise BagError(f"--time-unit: column {name['t']!r} holds date-times, not numbers in a unit")
        roles.remove("t")
    want = [(int(idx[r]), names[int(idx[r])]) for r in roles]  # type: ignore[arg-type]
    cols = _parse_fast(lines[1:], delim, [j for j, _ in want]) if not decimal_comma else None
    if cols is None:  # a bad row somewhere (or decimal commas): row by row, naming the first bad line
        ncol = max(i for i, _ in want) + 1
        cols = _parse_rows(path, lines[1:], delim, want, ncol, names, decimal_comma)
    col = dict(zip(roles, cols, strict=True))
    unit_of: dict[str, tuple[str, str]] = {}
    if dated:
        tu = unit_of[name["t"]] = ("ISO 8601", "values")
        t_ns = _datetime_ns(path, lines[1:], delim, int(idx["t"]), name["t"])  # type: ignore[arg-type]
        _stamps_ns(path, lines[1:], name["t"], t_ns * 1e-9)  # increasing, or the line named
        _check_time_unit(path, name["t"], t_ns * 1e-9, "s", "values")
        notes.append(f"time column {name['t']!r}: ISO 8601 date-times, taken from the first "
                     f"({_datetime(first[int(idx['t'])])}; microsecond resolution)")  # type: ignore[arg-type]
        roles.insert(0, "t")
    else:
        tu = unit_of[name["t"]] = _unit(path, name["t"], time_unit, "--time-unit", TIME_UNITS, "s", "time")
        t_s = col["t"] * TIME_UNITS[tu[0]]
        t_ns = _stamps_ns(path, lines[1:], name["t"], t_s)
        _check_time_unit(path, name["t"], t_s, *tu)
    acc = {}
    for r in roles[1:]:
        u = unit_of[name[r]] = _unit(path, name[r], units, "--units", ACC_UNITS, "m/s2", "acceleration")
        acc[r] = col[r] * (g if u[0] == "g" else ACC_UNITS[u[0]])
    if tu[1] in ("header", "name"):
        notes.append(f"time column {name['t']!r} in {tu[0]} (from the {tu[1]})")
    declared = {u for (u, how) in (unit_of[name[r]] for r in roles[1:]) if how == "header"}
    if declared:
        notes.append(f"accelerations in {', '.join(sorted(declared))} (from the header), converted to m/s²")
    seat = acc["z"]
    mean = float(np.mean(seat))
    detected = gravity is None
    gravity = _resolve_gravity(path, name["z"], mean, gravity, g, unit_of[name["z"]], notes)
    add = 0.0 if gravity == "included" else float(g)  # to the REP-145 convention of an IMU message
    zeros = np.zeros(seat.size)
    seat_s = _series(path, name["z"], t_ns, seat + add, acc.get("x", zeros), acc.get("y", zeros))
    floor_s = None
    if "fz" in acc:
        fmean = float(np.mean(acc["fz"]))
        if unit_of[name["fz"]][0] == "m/s2" and abs(fmean - 1.0) <= G_UNIT_TOL:
            _resolve_gravity(path, name["fz"], fmean, gravity, g, unit_of[name["fz"]], [])  # refuses
        if detect_gravity(fmean, g) not in (None, gravity):
            notes.append(f"floor column {name['fz']!r} mean {fmean:.4g} m/s² suggests gravity "
                         f"{detect_gravity(fmean, g)}, unlike the seat column: check the columns")
        floor_s = _series(path, name["fz"], t_ns, acc["fz"] + add, acc.get("fx", zeros), acc.get("fy", zeros))
    return CsvRecord(path=path, columns=names, delimiter=delim or "whitespace", time_column=name["t"],
                     seat_column=name["z"], floor_column=name.get("fz"), gravity=str(gravity),
                     gravity_detected=detected, seat_mean=mean, seat=seat_s, floor=floor_s, rows=n,
                     notes=notes, units=unit_of,
                     seat_axes={a: name[a] for a in ("x", "y") if a in name},
                     floor_axes={a[-1]: name[a] for a in ("fx", "fy") if a in name})
