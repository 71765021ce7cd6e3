"""Every answer says when it is not valid: each check fires alone on a signal built to trigger it (and its
text names the number and the criterion), none fires on clean signals; units through every route.

The signals are built here from first principles (sines, Gaussian noise, a clipped or frozen copy), so the
expected findings follow from how each signal was made, not from the code's output.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from compactor_ros.cli.main import main as cli_main
from compactor_ros.comfort import ComfortAccumulator, evaluate
from compactor_ros.comfort.checks import ChannelChecker, channel_findings, rate_limits
from compactor_ros.comfort.weightings import weighting
from compactor_ros.config import load_config
from compactor_ros.errors import CompactorError
from compactor_ros.measure import analyze_file, from_arrays
from compactor_ros.validity import CODES, STRICT_EXIT, ValidityError, finding, gate

G = 9.81
FS = 1000.0
DOCS = Path(__file__).resolve().parents[2] / "docs" / "validity.md"


def _ride(T: float = 60.0, fs: float = FS, seed: int = 0) -> np.ndarray:
    """A seat-like signal: a 2 Hz and a 6 Hz sine plus broadband noise, m/s², gravity removed."""
    t = np.arange(round(T * fs)) / fs
    rng = np.random.default_rng(seed)
    return (0.4 * np.sin(2 * np.pi * 2.0 * t) + 0.2 * np.sin(2 * np.pi * 6.0 * t + 0.3)
            + 0.1 * rng.standard_normal(t.size))


def _codes(fs: list[Any]) -> list[str]:
    return [f.code if hasattr(f, "code") else f["code"] for f in fs]


def _write(path: Path, header: str, cols: list[np.ndarray], delim: str = ",") -> Path:
    np.savetxt(path, np.column_stack(cols), delimiter=delim, header=header, comments="", fmt="%.9g")
    return path


# --- the table and the docs ---------------------------------------------------------------------------
def test_every_code_has_a_section_in_the_docs() -> None:
    text = DOCS.read_text()
    sections = set(re.findall(r"^### ([A-Z_]+)\s*$", text, re.M))
    assert sections == set(CODES), (sorted(set(CODES) - sections), sorted(sections - set(CODES)))


def test_gate_withholds_the_verdicts_an_invalid_finding_names() -> None:
    d = {"comfort": "not uncomfortable", "health_zone": "below", "vdv_zone": "below",
         "eu_action_exceeded": False, "validity": "basic method (a_w) adequate",
         "basic_method_adequate": True}
    gate(d, [finding("CHANNEL_DEAD", "x", source="seat")])
    assert d["comfort"] == d["health_zone"] == d["validity"] == "not evaluated: CHANNEL_DEAD"
    assert d["eu_action_exceeded"] is None and d["basic_method_adequate"] is None and d["valid"] is False
    d2 = {"comfort": "not uncomfortable"}
    gate(d2, [finding("RATE_BAND_TRUNCATED", "y")])   # a warning withholds nothing
    assert d2["comfort"] == "not uncomfortable" and d2["valid"] is True and d2["warnings"][0]["code"]


# --- clean signals raise nothing --------------------------------------------------------------------------
@pytest.mark.parametrize("fs", [200.0, 1000.0, 4096.0])
def test_clean_signals_raise_no_finding(fs: float) -> None:
    a = _ride(fs=fs)
    r = evaluate(a, fs, floor=1.3 * a + 0.01 * np.cos(np.arange(a.size)), x=0.5 * a[::-1], y=0.3 * a)
    assert r.findings == [] and r.to_dict()["valid"] is True
    acc = ComfortAccumulator(fs, with_floor=True)
    for v in a:
        acc.add(v, floor=1.3 * v)
    assert acc.result().findings == []


def test_a_quantized_sine_is_not_saturated() -> None:
    """A logger's quantized sine has flat tops at its peak every cycle, approached with a slope ~0."""
    t = np.arange(60_000) / FS
    q = np.round(np.sin(2 * np.pi * 2 * t) * 1000) / 1000
    assert channel_findings(q, FS) == []


# --- each check alone --------------------------------------------------------------------------------------
def test_rate_too_low_is_refused_and_a_truncated_band_warned() -> None:
    wk = weighting("Wk")
    refuse, top = rate_limits(wk)
    # the upper -3 dB frequency of Wk from the Annex A magnitude: |W| = max/sqrt(2) between 16 and 17 Hz
    f = np.linspace(10, 30, 20001)
    peak = wk.magnitude(np.geomspace(0.1, 100, 100000)).max()
    assert abs(refuse - f[np.argmin(np.abs(wk.magnitude(f) - peak / 2**0.5))]) < 0.05
    assert top == 80.0
    with pytest.raises(ValidityError, match=r"RATE_TOO_LOW"):
        evaluate(_ride(fs=30.0), 30.0)
    r = evaluate(_ride(fs=50.0), 50.0)
    assert _codes(r.findings) == ["RATE_BAND_TRUNCATED"]
    assert "25 Hz" in r.findings[0].message and "80 Hz" in r.findings[0].message
    assert r.to_dict()["comfort"] != "not evaluated"   # a warning: the verdict stands, flagged
    assert evaluate(_ride(fs=160.0), 160.0).findings == []


def test_short_records() -> None:
    r = evaluate(_ride(T=2.0), FS)
    assert _codes(r.findings) == ["RECORD_TOO_SHORT", "PSD_RESOLUTION"]
    d = r.to_dict()
    assert d["comfort"] == d["validity"] == d["health_zone"] == "not evaluated: RECORD_TOO_SHORT"
    assert "2 s < 10 s" in r.findings[0].message
    # 15 s: long enough for a verdict, 2 Welch averages of 10 s at 50 % overlap
    r = evaluate(_ride(T=15.0), FS)
    assert _codes(r.findings) == ["PSD_FEW_AVERAGES"] and "2 Welch average" in r.findings[0].message
    assert evaluate(_ride(T=20.0), FS).findings == []   # 3 averages


def test_saturation() -> None:
    a = _ride()
    rail = 0.45
    clipped = np.clip(a, -10, rail)
    f = channel_findings(clipped, FS)
    assert _codes(f) == ["SATURATED"] and f"{rail:.4g} m/s²" in f[0].message
    pct = 100 * np.mean(clipped == rail)
    assert f[0].value == pytest.approx(pct, rel=1e-9)
    d = evaluate(clipped, FS).to_dict()
    assert d["comfort"] == "not evaluated: SATURATED" and d["eu_action_exceeded"] is None
    # one long flat run at the extreme (a single overload of 20 ms) is saturation too
    one = a.copy()
    i = int(np.argmax(a))
    one[i - 10:i + 10] = a[i] + 1.0
    assert _codes(channel_findings(one, FS)) == ["SATURATED"]


def test_dead_and_stuck_channels() -> None:
    dead = channel_findings(np.full(60_000, G), FS)
    assert _codes(dead) == ["CHANNEL_DEAD"] and dead[0].value == 0.0
    a = _ride()
    a[10_000:10_300] = a[10_000]          # 0.3 s frozen: a warning
    f = channel_findings(a, FS)
    assert _codes(f) == ["CHANNEL_STUCK"] and f[0].severity == "warning"
    for k in range(12):                   # 12 × 0.3 s = 6 % of 60 s: invalid
        a[4000 * k:4000 * k + 300] = a[4000 * k]
    f = channel_findings(a, FS)
    assert f[0].code == "CHANNEL_STUCK" and f[0].severity == "invalid"


def test_a_dead_floor_voids_seat_only() -> None:
    a = _ride()
    d = evaluate(a, FS, floor=np.zeros(a.size)).to_dict()
    assert _codes(d["warnings"]) == ["CHANNEL_DEAD"] and d["warnings"][0]["source"] == "floor"
    assert d["verdicts_withheld"] == {"seat": ["CHANNEL_DEAD"]}
    assert d["comfort"] and not str(d["comfort"]).startswith("not evaluated")


def test_mean_checks_of_the_api() -> None:
    a = _ride()
    assert _codes(evaluate(a + 1.0, FS).findings) == ["ACC_UNIT"]
    assert _codes(evaluate(a + 1.0 - G, FS).findings) == ["ACC_UNIT"]  # g units, then g [m/s²] subtracted
    assert _codes(evaluate(a + G, FS).findings) == ["GRAVITY_MEAN"]


def test_a_mean_left_in_is_judged_by_what_its_transient_does() -> None:
    """The truth is the same signal without the offset: how much the offset's start transient changed a_w
    and VDV. Under 1 % of both: no finding; gravity left in (+g) or removed twice (-g): invalid, the verdicts
    withheld, the same in the streaming accumulator; the estimated share of a_w is within 25 % of the true
    one."""
    from compactor_ros.comfort.checks import mean_transient
    from compactor_ros.comfort.weightings import weighting as wt

    a = _ride()
    r0 = evaluate(a, FS)
    for m in (0.2, 0.5, -0.5):
        r = evaluate(a + m, FS)
        assert abs(r.vdv / r0.vdv - 1) < 0.01 and abs(r.a_w / r0.a_w - 1) < 0.01
        assert r.findings == []
    for m in (G, -G, 3.0):
        r = evaluate(a + m, FS)
        true_share = 1 - r0.a_w / r.a_w
        est, _ = mean_transient(m, r.a_w, r.vdv, a.size / FS, wt("Wk"), FS)
        assert est == pytest.approx(true_share, rel=0.25), (m, est, true_share)
        assert _codes(r.findings) == ["GRAVITY_MEAN"] and r.findings[0].severity == "invalid", m
        d = r.to_dict()
        assert d["comfort"].startswith("not evaluated: GRAVITY_MEAN") and d["valid"] is False
    acc = ComfortAccumulator(FS)
    acc.add_block(a + G)
    assert [(f.code, f.message) for f in acc.result().findings] == [
        (f.code, f.message) for f in evaluate(a + G, FS).findings]
    # an IMU upside down reads -g at rest: after g is subtracted the mean is -2g, and the finding says why
    (f,) = evaluate(-a - 2 * G, FS).findings
    assert f.code == "GRAVITY_MEAN" and "upside down" in f.message and f.severity == "invalid"
    assert "upside down" not in evaluate(a - G, FS).findings[0].message  # -g: removed twice, not flipped
    # the floor channel too: its offset inflates the floor a_w and so SEAT (only SEAT is withheld)
    fl = 1.3 * a
    ok = evaluate(a, FS, floor=fl)
    r = evaluate(a, FS, floor=fl - G)  # a floor IMU that had gravity removed, then g subtracted again
    assert r.findings and [(f.code, f.source, f.invalidates) for f in r.findings] == [
        ("GRAVITY_MEAN", "floor", ("seat",))]
    assert r.seat_value < 0.95 * ok.seat_value  # what the check is for: SEAT read low
    d = r.to_dict()
    assert d["comfort"] == ok.to_dict()["comfort"] and d["verdicts_withheld"] == {"seat": ["GRAVITY_MEAN"]}
    acc = ComfortAccumulator(FS, with_floor=True)
    acc.add_block(a, floor=fl - G)
    assert [(f.code, f.message) for f in acc.result().findings] == [(f.code, f.message) for f in r.findings]


@pytest.mark.parametrize("cut", [1, 7, 2048, 5000])
def test_checks_do_not_depend_on_the_blocks(cut: int) -> None:
    a = np.clip(_ride(), -10, 0.45)
    a[20_000:20_400] = a[20_000]
    whole = [(f.code, f.message) for f in channel_findings(a, FS)]
    c = ChannelChecker(FS)
    for i in range(0, a.size, cut):
        c.add(a[i:i + cut])
    assert [(f.code, f.message) for f in c.findings()] == whole and len(whole) == 2


def test_an_implausible_level_is_flagged_offline_and_streaming(tmp_path: Path) -> None:
    """a_w scales linearly with the signal: scaled to 9 m/s² no finding, to 11 m/s² VALUE_IMPLAUSIBLE (the
    10 m/s² bound), in evaluate() and in the streaming accumulator alike; a record in mm/s² with gravity
    removed and no unit in its header (mean 0: no unit check can see it) is flagged, its a_w 1000x."""
    a = _ride()
    a0 = evaluate(a, FS).a_w
    assert _codes(evaluate(a * 9.0 / a0, FS).findings) == []
    assert _codes(evaluate(a * 11.0 / a0, FS).findings) == ["VALUE_IMPLAUSIBLE"]
    acc = ComfortAccumulator(FS)
    acc.add_block(a * 11.0 / a0)
    res = acc.result()
    assert _codes(res.findings) == ["VALUE_IMPLAUSIBLE"] and res.a_w == pytest.approx(11.0, rel=1e-3)
    t = np.arange(a.size) / FS
    rec = analyze_file(_write(tmp_path / "mm.csv", "t,seat", [t, a * 1e3]), cfg=load_config())
    assert _codes(rec["warnings"]) == ["VALUE_IMPLAUSIBLE"]
    assert rec["a_w"] == pytest.approx(1e3 * a0, rel=1e-6)
    assert "mm/s" in rec["warnings"][0]["message"]


# --- units through every route -----------------------------------------------------------------------
@pytest.fixture()
def ride_csvs(tmp_path: Path) -> dict[str, Path]:
    t = np.arange(60_000) / FS
    a = _ride()
    fl = 0.8 * a
    return {
        "ms_plain": _write(tmp_path / "ms.csv", "Time;Seat Z;Floor Z", [t * 1e3, a + G, fl + G], ";"),
        "ms_header": _write(tmp_path / "msh.csv", "Time [ms];Seat Z [m/s2];Floor Z [m/s^2]",
                            [t * 1e3, a + G, fl + G], ";"),
        "g_plain": _write(tmp_path / "g.csv", "t,seat,floor", [t, (a + G) / G, (fl + G) / G]),
        "g_header": _write(tmp_path / "gh.csv", "t [s],Seat Z [g],Floor Z [g]",
                           [t, (a + G) / G, (fl + G) / G]),
        "mm_us": _write(tmp_path / "mm.csv", "t [µs],seat [mm/s²],floor [mm/s2]",
                        [t * 1e6, (a + G) * 1e3, (fl + G) * 1e3]),
        "si": _write(tmp_path / "si.csv", "t,seat,floor", [t, a + G, fl + G]),
        "xyz": _write(tmp_path / "xyz.csv", "Time [s];Seat X [g];Seat Y [g];Seat Z [g];Floor Z [g]",
                      [t, 0.5 * a[::-1] / G, 0.3 * a / G, (a + G) / G, (fl + G) / G], ";"),
    }


def test_units_from_headers_give_the_si_result(ride_csvs: dict[str, Path]) -> None:
    ref = analyze_file(ride_csvs["si"], cfg=load_config())
    assert ref["valid"] and ref["warnings"] == []
    for key in ("ms_header", "g_header", "mm_us"):
        rec = analyze_file(ride_csvs[key], cfg=load_config())
        assert rec["warnings"] == [] and rec["fs_hz"] == pytest.approx(FS)
        assert rec["a_w"] == pytest.approx(ref["a_w"], rel=1e-6), key
        assert rec["seat_value"] == pytest.approx(ref["seat_value"], rel=1e-6), key


def test_units_by_option(ride_csvs: dict[str, Path]) -> None:
    ref = analyze_file(ride_csvs["si"], cfg=load_config())
    rec = analyze_file(ride_csvs["ms_plain"], time_unit="ms", cfg=load_config())
    assert rec["a_w"] == pytest.approx(ref["a_w"], rel=1e-6)
    rec = analyze_file(ride_csvs["g_plain"], units="g", cfg=load_config())
    assert rec["a_w"] == pytest.approx(ref["a_w"], rel=1e-6)
    with pytest.raises(CompactorError, match="contradicts column"):
        analyze_file(ride_csvs["g_header"], units="m/s2", cfg=load_config())


@pytest.mark.parametrize(("key", "opts", "code", "needle"), [
    ("ms_plain", {}, "TIME_UNIT", "--time-unit ms"),
    ("ms_plain", {"time_unit": "s"}, "RATE_TOO_LOW", "1 Hz"),
    ("g_plain", {}, "ACC_UNIT", "--units g"),
    ("g_plain", {"gravity": "removed"}, "ACC_UNIT", "--units g --gravity included"),
    ("g_plain", {"gravity": "included"}, "ACC_UNIT", "a record in g"),
    ("si", {"gravity": "removed"}, "GRAVITY_STATE", "--gravity included"),
    ("g_header", {"gravity": "removed"}, "GRAVITY_STATE", "gravity is in the values"),
    ("si", {"units": "g"}, "ACC_UNIT", "the values are in m/s²"),
])
def test_contradicting_units_are_refused(ride_csvs: dict[str, Path], key: str, opts: dict[str, str],
                                         code: str, needle: str) -> None:
    with pytest.raises(ValidityError) as exc:
        analyze_file(ride_csvs[key], cfg=load_config(), **opts)
    assert exc.value.code == code and needle in str(exc.value), str(exc.value)


def test_three_axes_from_csv_columns(ride_csvs: dict[str, Path]) -> None:
    rec = analyze_file(ride_csvs["xyz"], cfg=load_config())
    assert rec["axes_measured"] == ["x", "y", "z"] and rec["warnings"] == []
    ax = rec["axes"]
    assert ax["x"]["weighting"] == ax["y"]["weighting"] == "Wd" and ax["z"]["weighting"] == "Wk"
    # a_v (eq 10) from the per-axis a_w with k 1.4, 1.4, 1 (health) and 1 (comfort)
    wx, wy, wz = (ax[a]["a_w"] for a in "xyz")
    assert rec["a_v_health"] == pytest.approx(np.sqrt((1.4 * wx) ** 2 + (1.4 * wy) ** 2 + wz**2), rel=1e-9)
    assert rec["a_v"] == pytest.approx(np.sqrt(wx**2 + wy**2 + wz**2), rel=1e-9)
    dom = max("xyz", key=lambda a: ax[a]["k_health"] * ax[a]["a_w"])
    assert rec["dominant_axis"] == dom
    assert rec["a8"] == pytest.approx(ax[dom]["k_health"] * ax[dom]["a_w"], rel=1e-9)   # 8 h


def test_the_api_route_checks_units() -> None:
    a = _ride()
    m = from_arrays((a + G) / G, FS, units="g", gravity="included")
    assert np.allclose(m.seat["z"], a, atol=1e-12)
    with pytest.raises(ValidityError, match="ACC_UNIT"):
        from_arrays((a + G) / G, FS, units="m/s2", gravity="removed")
    with pytest.raises(ValidityError, match="GRAVITY_STATE"):
        from_arrays(a, FS, gravity="included")


def test_the_cli_prints_the_findings_and_strict_exits(ride_csvs: dict[str, Path], tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    t = np.arange(60_000) / FS
    clipped = _write(tmp_path / "clip.csv", "t,seat", [t, np.clip(_ride(), -10, 0.45) + G])
    assert cli_main(["analyze", str(clipped)]) == 0
    out = capsys.readouterr().out
    assert "comfort             not evaluated: SATURATED" in out and "SATURATED (invalid): seat" in out
    assert cli_main(["analyze", str(clipped), "--strict"]) == STRICT_EXIT
    assert cli_main(["analyze", str(ride_csvs["si"]), "--strict"]) == 0
    capsys.readouterr()
    assert cli_main(["analyze", str(ride_csvs["ms_plain"])]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[TIME_UNIT]" in err[0] and "--time-unit ms" in err[0]


def test_a_bag_of_the_project_is_warning_free(tmp_path: Path) -> None:
    """A packaged scenario written as the graph's bag (write_sim_bag: same topics and stamps)."""
    from compactor_ros.bag.simbag import write_sim_bag
    from compactor_ros.sim import simulate

    cfg = load_config().with_overrides({"run.model": "3d", "run.seat": "sac+nss"})
    bag = tmp_path / "run"
    write_sim_bag(bag, simulate(cfg))
    rec = analyze_file(bag, cfg=load_config())
    assert rec["warnings"] == [] and rec["valid"] is True, rec["warnings"]


def _rosbags_bag(path: Path, seat: dict[str, np.ndarray], floor: np.ndarray, scale: float = 1.0,
                 stamp_step: int = 1) -> Path:
    """A bag written by another library (rosbags): seat and floor IMUs at FS, gravity on z (REP-145),
    every acceleration multiplied by ``scale`` (1/G: a driver that publishes g), the header stamps on a
    clock of ``stamp_step`` sample intervals (1: every sample its own stamp)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from test.unit.test_bag_reader import IMU, TS

    T = TS.types

    def msg(n: int, frame: str, x: float, y: float, z: float) -> bytes:
        m = T[IMU](
            header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                sec=n // 1_000_000_000, nanosec=n % 1_000_000_000), frame_id=frame),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.array([-1.0] + [0.0] * 8),
            angular_velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
            angular_velocity_covariance=np.array([-1.0] + [0.0] * 8),
            linear_acceleration=T["geometry_msgs/msg/Vector3"](x=x * scale, y=y * scale, z=z * scale),
            linear_acceleration_covariance=np.zeros(9))
        return TS.serialize_cdr(m, IMU)

    ns = 1_000_000_000 + np.arange(seat["z"].size) * 1_000_000
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cs = w.add_connection("/seat/imu", IMU, typestore=TS)
        cf = w.add_connection("/cab_floor/imu", IMU, typestore=TS)
        for i, n in enumerate(ns.tolist()):
            st = int(ns[i - i % stamp_step])
            w.write(cs, n, msg(st, "seat", seat["x"][i], seat["y"][i], seat["z"][i] + G))
            w.write(cf, n, msg(st, "cab_floor", 0.0, 0.0, floor[i] + G))
    return path


def test_three_axes_and_units_of_a_bag_by_another_writer(tmp_path: Path) -> None:
    a = _ride()
    seat = {"x": 0.6 * a[::-1], "y": 0.2 * a, "z": a}
    rec = analyze_file(_rosbags_bag(tmp_path / "xyz", seat, 0.8 * a), cfg=load_config())
    assert rec["axes_measured"] == ["x", "y", "z"] and rec["warnings"] == []
    ref = evaluate(a, FS, floor=0.8 * a, x=seat["x"], y=seat["y"])
    assert rec["a_v_health"] == pytest.approx(ref.a_v_health, rel=1e-9)
    assert rec["axes"]["x"]["a_w"] == pytest.approx(ref.a_wx, rel=1e-9)
    # the same bag from a driver publishing g: refused by default, evaluated with --units g
    g_bag = _rosbags_bag(tmp_path / "g", seat, 0.8 * a, scale=1 / G)
    with pytest.raises(ValidityError, match="ACC_UNIT"):
        analyze_file(g_bag, cfg=load_config())
    rec_g = analyze_file(g_bag, units="g", cfg=load_config())
    assert rec_g["a_w"] == pytest.approx(rec["a_w"], rel=1e-9) and rec_g["warnings"] == []
    # the same sensor mounted on its side (its x vertical: gravity on x, z mean 0): refused, not read as a
    # driver that removed gravity with the fore-aft channel as the vertical
    side = _rosbags_bag(tmp_path / "side", {"x": a + G, "y": seat["y"], "z": seat["x"] - G}, 0.8 * a)
    with pytest.raises(ValidityError, match=r"AXIS_ORIENTATION") as e:
        analyze_file(side, cfg=load_config())
    assert "vertical is its x axis" in str(e.value)
    # a 10° slope: g sin 10° on x is out of W_d's band; the x numbers and a_v are those without it
    tilt = _rosbags_bag(tmp_path / "tilt", {**seat, "x": seat["x"] + G * np.sin(np.radians(10.0))}, 0.8 * a)
    rec_t = analyze_file(tilt, cfg=load_config())
    assert rec_t["warnings"] == [] and rec_t["a_v_health"] == pytest.approx(rec["a_v_health"], rel=1e-9)
    for key in ("a_w", "vdv", "mtvv"):
        assert rec_t["axes"]["x"][key] == pytest.approx(rec["axes"]["x"][key], rel=1e-9), key


def test_stamps_coarser_than_the_samples_give_no_verdict(tmp_path: Path) -> None:
    """A 1 kHz IMU stamped on a 10 ms clock: nine messages in ten repeat a stamp; keeping the first of each
    would evaluate the record at 100 Hz from a tenth of it. STAMP_ORDER, invalid, naming the 10 per stamp."""
    a = _ride(20.0)
    seat = {"x": np.zeros(a.size), "y": np.zeros(a.size), "z": a}
    rec = analyze_file(_rosbags_bag(tmp_path / "q", seat, 0.8 * a, stamp_step=10), cfg=load_config())
    st = [w for w in rec["warnings"] if w["code"] == "STAMP_ORDER"]
    assert len(st) == 1 and st[0]["severity"] == "invalid" and rec["valid"] is False
    assert st[0]["value"] == pytest.approx(90.0, abs=0.1)
    assert "10 messages per distinct stamp" in st[0]["message"]
    assert str(rec["comfort"]).startswith("not evaluated")
