"""Measured data as CSV: ``compactor analyze FILE.csv`` (and ``calibrate --csv``) give the bag's numbers.

Truth: the same samples written as a bag by two independent writers (the project's BagWriter and rosbags'
Writer) and analysed through the bag path; the CSV path must give the same metrics (to 1e-9) and the same
timing report (jitter, resampling, gaps). Bad files must give one line naming the file, line and column.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from compactor_ros.bag.csvfile import is_csv, read_csv
from compactor_ros.cli.main import main
from test.unit.test_metrics import _W

G = 9.81
FS = 250.0
METRICS = ("a_rms", "a_w", "vdv", "mtvv", "mtvv_exponential", "crest_factor", "mtvv_ratio", "vdv_ratio",
           "psd_peak", "psd_peak_hz", "psd_peak_below_4hz", "psd_peak_below_4hz_hz", "a8", "vdv_exposure",
           "seat_value", "seat_vdv_value", "floor_a_w", "duration_s", "fs_hz", "samples")


def _samples(jitter: float = 0.0, gap: tuple[float, float] | None = None, seed: int = 3, T: float = 24.0):
    """Stamps [ns] (from 5 s), seat and floor acceleration without gravity [m/s²]."""
    rng = np.random.default_rng(seed)
    k = np.arange(round(T * FS))
    t = k / FS + rng.uniform(-jitter, jitter, k.size) / FS
    t[0] = 0.0
    if gap is not None:
        t = t[~((t >= gap[0]) & (t < gap[0] + gap[1]))]
    floor = 0.8 * np.sin(2 * np.pi * 2.5 * t) + 0.3 * np.sin(2 * np.pi * 7.0 * t + 1.0)
    seat = 0.4 * np.sin(2 * np.pi * 2.5 * t - 0.3) + 0.05 * rng.standard_normal(t.size)
    ns = 5_000_000_000 + np.rint(t * 1e9).astype(np.int64)
    return ns, seat, floor


def _write_bag(path: Path, ns, seat, floor, writer: str) -> None:
    if writer == "rosbags":
        from rosbags.rosbag2 import StoragePlugin, Writer

        from test.unit.test_bag_reader import IMU, TS, _imu

        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            con = {k: w.add_connection(f"/{k}/imu", IMU, typestore=TS) for k in ("cab_floor", "seat")}
            for n, a, b in zip(ns.tolist(), seat.tolist(), floor.tolist(), strict=True):
                w.write(con["cab_floor"], n, TS.serialize_cdr(_imu(n, b + G, "cab_floor"), IMU))
                w.write(con["seat"], n, TS.serialize_cdr(_imu(n, a + G, "seat"), IMU))
        return
    from compactor_ros.bag.simbag import cdr_imu
    from compactor_ros.bag.writer import BagWriter

    with BagWriter(path) as w:
        w.add_topic("/cab_floor/imu", "sensor_msgs/msg/Imu")
        w.add_topic("/seat/imu", "sensor_msgs/msg/Imu")
        for n, a, b in zip(ns.tolist(), seat.tolist(), floor.tolist(), strict=True):
            w.write("/cab_floor/imu", cdr_imu(n, "cab_floor", b + G), n)
            w.write("/seat/imu", cdr_imu(n, "seat", a + G), n)


def _write_csv(path: Path, ns, seat, floor, *, gravity: bool = True, delim: str = ",",
               header: str | None = None) -> Path:
    add = G if gravity else 0.0
    with open(path, "w") as fh:
        fh.write("# exported by a data logger\n")
        fh.write((header if header is not None else delim.join(("time_s", "seat_z", "floor_z"))) + "\n")
        for n, a, b in zip(ns.tolist(), seat.tolist(), floor.tolist(), strict=True):
            fh.write(delim.join((f"{n // 10**9}.{n % 10**9:09d}", repr(a + add), repr(b + add))) + "\n")
    return path


def _analyze(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[list[dict], str]:
    rc = main(["analyze", *argv, "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out), err


def _same_metrics(a: dict, b: dict) -> None:
    for k in METRICS:
        assert a[k] == pytest.approx(b[k], rel=1e-9, abs=1e-12), k
    assert a["validity"] == b["validity"] and a["comfort"] == b["comfort"]


@pytest.mark.parametrize("writer", ["compactor", "rosbags"])
@pytest.mark.parametrize(("jitter", "gap"), [(0.0, None), (0.2, (9.0, 0.3))])
def test_csv_equals_bag_for_the_same_samples(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             writer: str, jitter: float, gap: tuple[float, float] | None):
    ns, seat, floor = _samples(jitter, gap)
    bag = tmp_path / "bag"
    _write_bag(bag, ns, seat, floor, writer)
    sheet = _write_csv(tmp_path / "logger.csv", ns, seat, floor)
    (b,), _ = _analyze(capsys, str(bag))
    (c,), err = _analyze(capsys, str(sheet))
    _same_metrics(c, b)
    assert c["timing"] == b["timing"]                     # same grid, jitter statistics and gaps
    assert c["timing"]["resampled"] is (jitter > 0) and len(c["timing"]["gaps"]) == (gap is not None)
    assert c["source"] == "csv" and c["topic"] == "seat_z" and c["floor_topic"] == "floor_z"
    assert c["csv"]["gravity_in_file"] == "included" and c["csv"]["gravity_detected"]
    assert "gravity included in the file (detected" in err    # said, not silent
    if gap is not None:
        assert "gap" in err
    # independent check of the level: the 2.5 Hz seat sine (0.4 m/s² peak) dominates a_w
    W = _W("Wk", 2.5)
    assert c["a_w"] == pytest.approx(math.hypot(0.4 * W / math.sqrt(2), 0.05 * 0.5), rel=0.06)


def test_gravity_removed_gives_the_same_a_w(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ns, seat, floor = _samples(0.1)
    inc = _write_csv(tmp_path / "with_g.csv", ns, seat, floor, gravity=True)
    rem = _write_csv(tmp_path / "without_g.csv", ns, seat, floor, gravity=False)
    (a,), _ = _analyze(capsys, str(inc))
    (b,), err = _analyze(capsys, str(rem))
    _same_metrics(b, a)
    assert b["csv"]["gravity_in_file"] == "removed" and b["gravity_subtracted"] == 0.0
    assert "gravity removed in the file (detected" in err
    assert b["raw_z_mean"] == pytest.approx(float(np.mean(seat)), abs=1e-3)
    assert a["raw_z_mean"] == pytest.approx(G + float(np.mean(seat)), abs=1e-3)
    # stated instead of detected: the same numbers, nothing said about detection
    (c,), err = _analyze(capsys, str(rem), "--gravity", "removed")
    _same_metrics(c, a)
    assert not c["csv"]["gravity_detected"] and "gravity removed in the file (detected" not in err


def test_semicolon_decimal_comma_whitespace_and_named_columns(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    ns, seat, floor = _samples(T=12.0)
    (ref,), _ = _analyze(capsys, str(_write_csv(tmp_path / "ref.csv", ns, seat, floor)))
    # European export: ';' and decimal commas; a .txt name (found by content)
    eu = tmp_path / "eu.txt"
    with open(eu, "w") as fh:
        fh.write("Zeit;Sitz;Boden\n")
        for n, a, b in zip(ns.tolist(), seat.tolist(), floor.tolist(), strict=True):
            fh.write(f"{n // 10**9},{n % 10**9:09d};{repr(a + G).replace('.', ',')};"
                     f"{repr(b + G).replace('.', ',')}\n")
    (e,), _ = _analyze(capsys, str(eu), "--seat-column", "sitz", "--floor-column", "Boden")
    _same_metrics(e, ref)
    ws = _write_csv(tmp_path / "ws.dat", ns, seat, floor, delim="  ", header="t  seat_acc  floor_acc")
    (w,), _ = _analyze(capsys, str(ws))
    _same_metrics(w, ref)
    # time not first, seat chosen by name, no floor: no SEAT
    reo = tmp_path / "reordered.csv"
    with open(reo, "w") as fh:
        fh.write("seat,temperature,t\n")
        for n, a in zip(ns.tolist(), seat.tolist(), strict=True):
            fh.write(f"{a + G!r},21.5,{n // 10**9}.{n % 10**9:09d}\n")
    (r,), _ = _analyze(capsys, str(reo), "--time-column", "t")
    assert r["a_w"] == pytest.approx(ref["a_w"], rel=1e-9) and r["seat_value"] is None


def test_metrics_csv_output_has_units_and_the_json_numbers(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    ns, seat, floor = _samples(T=12.0)
    a = _write_csv(tmp_path / "a.csv", ns, seat, floor)
    b = _write_csv(tmp_path / "b.csv", ns, 0.5 * seat, floor)
    out = tmp_path / "out" / "metrics.csv"
    recs, err = _analyze(capsys, str(a), str(b), "--baseline", str(a), "--csv", str(out))
    assert f"wrote {out}" in err
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2
    head = list(rows[0])
    for col in ("a_w [m/s^2]", "VDV [m/s^1.75]", "MTVV [m/s^2]", "SEAT [%]", "A(8) [m/s^2]", "fs [Hz]",
                "duration [s]", "PSD max below 4 Hz [m^2/s^3]", "a_w reduction vs baseline [%]",
                "PSD max <4 Hz reduction vs baseline [%]"):
        assert col in head, col
    for row, rec in zip(rows, recs, strict=True):
        assert float(row["a_w [m/s^2]"]) == rec["a_w"] and float(row["SEAT [%]"]) == rec["seat_value"]
        assert row["signal"] == "seat_z" and row["file"] == rec["file"]
    # b is the same record at half the seat level: a_w and VDV reduced by (1 − a_w,b/a_w,a)
    red = 100 * (recs[0]["a_w"] - recs[1]["a_w"]) / recs[0]["a_w"]
    assert float(rows[1]["a_w reduction vs baseline [%]"]) == pytest.approx(red, rel=1e-12)
    assert float(rows[0]["a_w reduction vs baseline [%]"]) == 0.0


def test_text_table_has_units_and_the_source(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ns, seat, floor = _samples(T=12.0)
    a = _write_csv(tmp_path / "a.csv", ns, seat, floor)
    assert main(["analyze", str(a), "--baseline", str(a)]) == 0
    out = capsys.readouterr().out
    assert "[column seat_z]" in out
    assert "time 'time_s' [s], seat 'seat_z' [m/s², assumed], floor 'floor_z' [m/s², assumed]" in out
    assert "SEAT                " in out and " %  (a_w seat / a_w floor" in out
    assert "validity            basic method (a_w) adequate" in out
    assert "a_w [m/s^2]" in out and "VDV [m/s^1.75]" in out   # the comparison table's header has units
    assert "100·(baseline − value)/baseline" in out


def test_is_csv_by_content(tmp_path: Path) -> None:
    ns, seat, floor = _samples(T=2.0)
    bag = tmp_path / "bag"
    _write_bag(bag, ns, seat, floor, "compactor")
    mcap = next(bag.glob("*.mcap"))
    disguised = tmp_path / "really_mcap.csv"
    disguised.write_bytes(mcap.read_bytes())
    assert not is_csv(bag) and not is_csv(mcap) and not is_csv(disguised)
    assert is_csv(_write_csv(tmp_path / "rows.log", ns, seat, floor))
    named = tmp_path / "text.mcap"
    named.write_text("t,a\n0,1\n")
    assert not is_csv(named)   # named as a bag's storage: the bag reader says what is wrong


BAD = {
    "noheader": ("0.0,9.81\n0.01,9.82\n0.02,9.80\n", [], "no header row"),
    "nonnumeric": ("t,seat\n0.0,9.81\n0.01,oops\n0.02,9.80\n", [],
                   ":3: column 'seat': 'oops' is not a number"),
    "unknown": ("t,seat\n0.0,9.81\n0.01,9.82\n", ["--seat-column", "chair"],
                "--seat-column 'chair': no such column; columns: t, seat"),
    "backwards": ("t,seat\n0.0,9.81\n0.02,9.82\n0.01,9.80\n", [],
                  ":4: column 't': time 0.01 s is not after the previous row's 0.02 s"),
    "repeated": ("t,seat\n0.0,9.81\n0.01,9.82\n0.01,9.80\n", [], "is not after the previous row's"),
    "ambiguous": ("t,acc_x,acc_z\n0,0.1,9.8\n0.01,0.1,9.8\n", [],
                  "which column is the seat acceleration? give --seat-column NAME "
                  "(columns: t, acc_x, acc_z)"),
    "short": ("t,seat,floor\n0,9.8,9.8\n0.01,9.8\n", ["--floor-column", "floor"], ":3: 2 field(s)"),
    "g_units": ("t,seat\n0,1.01\n0.01,0.99\n0.02,1.0\n", [],
                "a record in g with gravity included; give --units g"),
    "nan": ("t,seat\n0,9.8\n0.01,nan\n", [], ":3: column 'seat': 'nan' is not a finite number"),
    "empty": ("# only a comment\n", [], "empty CSV file"),
    "dupname": ("t,seat,seat\n0,9.8,9.8\n0.01,9.8,9.8\n", [], "column name 'seat' appears twice"),
    "csvopt_on_bag": (None, ["--seat-column", "seat"], "--seat-column: applies to CSV files"),
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_bad_csv_one_line_error(kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text, extra, needle = BAD[kind]
    if text is None:
        ns, seat, floor = _samples(T=2.0)
        path = tmp_path / "bag"
        _write_bag(path, ns, seat, floor, "compactor")
    else:
        path = tmp_path / f"{kind}.csv"
        path.write_text(text)
    rc = main(["analyze", str(path), *extra])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2 and out == "" and len(lines) == 1, err
    assert lines[0].startswith("compactor analyze: error: ") and needle in lines[0], lines[0]
    if text is not None and kind not in ("unknown", "csvopt_on_bag"):
        assert str(path) in lines[0]


def test_exposure_hours_option_and_set_refuse_30_h_alike(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    ns, seat, floor = _samples(T=4.0)
    a = str(_write_csv(tmp_path / "a.csv", ns, seat, floor))
    msgs = []
    for argv in (["--exposure-hours", "30"], ["--set", "comfort.exposure_hours=30"]):
        assert main(["analyze", a, *argv]) == 2
        msgs.append(capsys.readouterr().err.strip())
    assert msgs[0] == msgs[1] == ("compactor analyze: error: comfort.exposure_hours: 30.0 h is outside the "
                                  "allowed range [0.01, 24.0]")
    (r,), _ = _analyze(capsys, a, "--exposure-hours", "24")
    assert r["exposure_hours"] == 24.0 and r["a8"] == pytest.approx(r["a_w"] * math.sqrt(3.0), rel=1e-12)


def test_read_csv_gives_the_bag_readers_series(tmp_path: Path) -> None:
    from compactor_ros.bag.reader import read_imu

    ns, seat, floor = _samples(0.3, (3.0, 0.2), T=8.0)
    bag = tmp_path / "bag"
    _write_bag(bag, ns, seat, floor, "compactor")
    rec = read_csv(_write_csv(tmp_path / "x.csv", ns, seat, floor, gravity=False), g=G)
    imu = read_imu(bag, "/seat/imu")
    assert rec.seat.stamp0_ns == imu.stamp0_ns
    np.testing.assert_array_equal(rec.seat.t, imu.t)
    np.testing.assert_allclose(rec.seat.az, imu.az, rtol=0, atol=1e-14)   # a + g, as the IMU message has
    u_c, u_b = rec.seat.uniform(), imu.uniform()
    assert u_c.report() == u_b.report()
    assert rec.floor is not None and rec.floor_column == "floor_z" and rec.gravity == "removed"


# --- what other tools write: a units row, a unit in the time column's name, ISO 8601 date-times ----------
def _rows(ns, seat, floor, time_text) -> list[str]:
    return [f"{time_text(n)},{a + G!r},{b + G!r}" for n, a, b in zip(ns.tolist(), seat.tolist(),
                                                                      floor.tolist(), strict=True)]


def test_units_row_time_suffix_and_iso_datetimes_give_the_same_numbers(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The same samples as a logger writes them in other layouts give the numbers of the plain file: a
    second header row of units (time in ms, accelerations in g), the unit as the time column's last name
    token (``time_us``), and ISO 8601 date-times (the logger's wall clock)."""
    import datetime

    ns, seat, floor = _samples(T=12.0)
    ns = ns - ns[0] + 1_000_000  # 1 ms from the origin: every row's time exact in µs and ms text
    (ref,), _ = _analyze(capsys, str(_write_csv(tmp_path / "ref.csv", ns, seat, floor)))
    ur = tmp_path / "units_row.csv"
    ur.write_text("Time,Seat Z,Floor Z\nms,g,g\n" + "\n".join(
        f"{n / 1e6!r},{(a + G) / G!r},{(b + G) / G!r}" for n, a, b in zip(ns.tolist(), seat.tolist(),
                                                                          floor.tolist(), strict=True)))
    (u,), err = _analyze(capsys, str(ur))
    _same_metrics(u, ref)
    assert "units from the header's second row (line 2)" in err
    assert u["csv"]["units"]["Time [ms]"] == {"unit": "ms", "from": "header"}
    us = tmp_path / "us.csv"
    us.write_text("time_us,seat_z,floor_z\n" + "\n".join(_rows(ns, seat, floor, lambda n: str(n // 1000))))
    (s,), err = _analyze(capsys, str(us))
    _same_metrics(s, ref)
    assert "time column 'time_us' in us (from the name)" in err
    t0 = datetime.datetime(2026, 12, 1, 7, 59, 59, 999000, tzinfo=datetime.timezone.utc)
    iso = tmp_path / "iso.csv"
    iso.write_text("timestamp,seat_z,floor_z\n" + "\n".join(_rows(
        ns, seat, floor, lambda n: (t0 + datetime.timedelta(microseconds=n // 1000)).isoformat(sep=" "))))
    (d,), err = _analyze(capsys, str(iso))
    _same_metrics(d, ref)
    assert "ISO 8601 date-times" in err and d["csv"]["units"]["timestamp"]["unit"] == "ISO 8601"


def test_a_unit_in_the_name_is_still_checked_and_an_option_corrects_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``time_ms`` holding µs makes a 1 Hz record: refused (TIME_UNIT) with the unit it more likely is, as an
    unnamed column is; ``--time-unit us`` corrects a name (not a bracketed header unit, which it may not
    contradict). A second row that is not units is data, refused as a bad number."""
    ns, seat, floor = _samples(T=12.0)
    ns = ns - ns[0]
    (ref,), _ = _analyze(capsys, str(_write_csv(tmp_path / "ref.csv", ns, seat, floor)))
    bad = tmp_path / "ms.csv"
    bad.write_text("time_ms,seat_z,floor_z\n" + "\n".join(_rows(ns, seat, floor, lambda n: str(n // 1000))))
    assert main(["analyze", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "TIME_UNIT" in err and "read as ms" in err and "give --time-unit us" in err
    (c,), _ = _analyze(capsys, str(bad), "--time-unit", "us")
    _same_metrics(c, ref)
    notunits = tmp_path / "notunits.csv"
    notunits.write_text("t,seat\nfirst,run\n0,9.8\n0.01,9.8\n")
    assert main(["analyze", str(notunits)]) == 2
    assert ":2: column 't': 'first' is not a number" in capsys.readouterr().err


def test_iso_datetimes_going_back_are_refused_naming_the_line(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "back.csv"
    p.write_text("timestamp,seat\n2026-12-01T08:00:00.000,9.8\n2026-12-01T08:00:00.010,9.8\n"
                 "2026-12-01T08:00:00.005,9.8\n")
    assert main(["analyze", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and ":4: column 'timestamp': time 0.005 s is not after" in err, err
    p.write_text("timestamp,seat\n2026-12-01T08:00:00.000,9.8\n2026-12-01T08:00:00.010Z,9.8\n")
    assert main(["analyze", str(p)]) == 2
    assert "time zone given in some rows, not in others" in capsys.readouterr().err
