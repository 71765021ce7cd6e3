"""ISO 7096 seat test (model/seat_input.py, study/seattest.py, ``compactor seattest``) against independent
truth:

- the class shapes against the analog Butterworth sections the HVLab toolbox writes (complex H(jω), its Q's);
- the generated input against its target: Welch PSD (the project's estimator, Hann 10 s) averaged in
  1/3-octave bands within the class tolerance, r.m.s. through a time-domain 8-pole Butterworth band-pass
  (scipy) equal to the class r.m.s.;
- the SEAT of the linear passive seat against sqrt(int |T|^2 |W_k|^2 G df / int |W_k|^2 G df) with the
  analytic 1-DOF T(f) (k + jωc)/(k − mω² + jωc);
- the damping test against the analytic peak of that T.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from compactor_ros.cli.main import main
from compactor_ros.comfort.psd import welch_psd
from compactor_ros.comfort.weightings import weighting
from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.model.seat_input import CLASSES, InputClass, butterworth_gain2, synthesize
from compactor_ros.study.seattest import (
    Limits,
    damping_test,
    input_check,
    load_class_file,
    resolve_class,
    run_seat_test,
    third_octave_bands,
)

#: Q factors of the Butterworth sections (hvtestsignal.m's table): 2, 4, 8 poles.
_Q = {2: (0.7071,), 4: (0.541, 1.306), 8: (0.510, 0.601, 0.900, 2.563)}


def _sections(f: np.ndarray, order: int, fc: float, kind: str) -> np.ndarray:
    s = 2j * np.pi * f
    w = 2 * np.pi * fc
    h = np.ones_like(s)
    if order == 1:
        return w / (s + w) if kind == "lowpass" else s / (s + w)
    for q in _Q[order]:
        num = s**2 if kind == "highpass" else w**2
        h = h * num / (s**2 + w * s / q + w**2)
    return h


@pytest.mark.parametrize("order", [1, 2, 4, 8])
@pytest.mark.parametrize("kind", ["highpass", "lowpass"])
def test_butterworth_gain_is_the_sections_magnitude(order, kind):
    f = np.geomspace(0.05, 200.0, 500)
    ref = np.abs(_sections(f, order, 3.0, kind)) ** 2
    # the toolbox's Q's are rounded to 3-4 digits: 1e-3 relative
    assert np.allclose(butterworth_gain2(f, order, 3.0, kind), ref, rtol=2e-3, atol=1e-12)


def test_class_levels_agree_with_the_source_psd_scale():
    """The PSD scale that gives each class's r.m.s. is the one the source writes, within 1 % (EM7: its two
    numbers disagree by 8.7 % in PSD, 4.4 % in r.m.s.; the input follows the r.m.s., docs/seattest.md)."""
    for name, c in CLASSES.items():
        diff = c.describe()["source_scale_vs_rms_pct"]
        if name == "EM7":
            assert diff == pytest.approx(-8.7, abs=0.3)
        else:
            assert abs(diff) < 1.0, (name, diff)


@pytest.mark.parametrize("name", sorted(CLASSES))
def test_generated_input_matches_its_target(name):
    from scipy.signal import butter, sosfilt

    c = CLASSES[name]
    fs, n = 200.0, 120_000  # 600 s
    a = synthesize(c, n, fs, seed=7)
    p = welch_psd(a, fs, segment_s=10.0, overlap=0.5)
    lo, hi = c.band_hz
    peak = c.peak()[1]
    bands = third_octave_bands(lo, hi)
    assert len(bands) >= 10
    for b_lo, _, b_hi in bands:
        m = (p.f >= b_lo) & (p.f < b_hi)
        assert abs(p.G[m].mean() - c.psd(p.f[m]).mean()) <= c.tolerance * peak
    sos = np.vstack([butter(8, lo, "highpass", fs=fs, output="sos"),
                     butter(8, hi, "lowpass", fs=fs, output="sos")])
    band = sosfilt(sos, np.tile(a, 2))[n:]  # the record is periodic: the second pass is in steady state
    assert float(np.std(band)) == pytest.approx(c.a_rms, rel=3e-3)
    kurt = float(np.mean((a - a.mean()) ** 4) / np.var(a) ** 2)
    assert 2.7 < kurt < 3.3  # Gaussian-like, not a periodic signal of few lines


def test_synthesis_is_deterministic_per_seed():
    c = CLASSES["EM3"]
    a = synthesize(c, 4096, 100.0, seed=3)
    assert np.array_equal(a, synthesize(c, 4096, 100.0, seed=3))
    assert not np.allclose(a, synthesize(c, 4096, 100.0, seed=4))
    with pytest.raises(ConfigError, match="above the synthesis limit"):
        synthesize(c, 4096, 20.0, seed=0)


def test_input_check_flags_a_wrong_level():
    c = CLASSES["EM5"]
    a = synthesize(c, 60_000, 500.0, seed=1)
    ok = input_check(a, 500.0, c)
    assert ok["within"] and abs(ok["rms_error_pct"]) < 1e-6
    bad = input_check(1.2 * a, 500.0, c)
    assert not bad["within"] and bad["rms_error_pct"] == pytest.approx(20.0, rel=1e-9)


def _analytic_seat(cls: InputClass, k: float, c: float, m: float) -> float:
    f = np.linspace(0.01, 100.0, 200_001)
    w = 2 * np.pi * f
    t2 = np.abs((k + 1j * w * c) / (k - m * w**2 + 1j * w * c)) ** 2
    wk2 = np.abs(weighting("Wk").response(f)) ** 2
    g = cls.psd(f)
    return math.sqrt(float(np.sum(t2 * wk2 * g) / np.sum(wk2 * g)))


def test_seat_and_damping_of_the_linear_passive_seat_are_analytic():
    cfg = load_config(None, {"run.seat": "passive"})
    k, c, m = float(cfg.seat.passive.k_s), float(cfg.seat.passive.c_s), float(cfg.seat.mass)
    cls = CLASSES["EM5"]
    r = run_seat_test(cfg, cls, Limits(seat=0.9, damping=2.5, source="test"), repeats=2, duration_s=60.0,
                      damping={"points": 25, "refine": 10})
    seat = r["persons"][0]["seat_ratio"]
    assert seat == pytest.approx(_analytic_seat(cls, k, c, m), rel=5e-3)
    wn = math.sqrt(k / m)
    zeta = c / (2 * math.sqrt(k * m))
    fr = np.linspace(0.2, 3.0, 200_001) * wn
    tr = np.sqrt((1 + (2 * zeta * fr / wn) ** 2) / ((1 - (fr / wn) ** 2) ** 2 + (2 * zeta * fr / wn) ** 2))
    d = r["damping_test"]
    assert d["transmissibility"] == pytest.approx(float(tr.max()), rel=2e-3)
    assert d["resonance_hz"] == pytest.approx(float(fr[np.argmax(tr)] / (2 * np.pi)), rel=1e-2)
    assert r["seat_test"]["verdict"] == "pass" and r["damping_test"]["verdict"] == "pass"
    assert r["verdict"] == "pass" and r["valid"]
    r2 = run_seat_test(cfg, cls, Limits(seat=0.5, damping=1.5), repeats=1, duration_s=30.0,
                       damping={"points": 15, "refine": 6})
    assert r2["seat_test"]["verdict"] == "fail" and r2["damping_test"]["verdict"] == "fail"
    assert r2["verdict"] == "fail"


def test_no_limit_is_not_a_verdict():
    cfg = load_config(None, {"run.seat": "passive"})
    r = run_seat_test(cfg, CLASSES["EM3"], Limits(), repeats=1, duration_s=20.0,
                      damping={"points": 12, "refine": 4})
    assert r["seat_test"]["verdict"] == "not evaluated: TEST_LIMIT_MISSING"
    assert r["damping_test"]["verdict"] == "not evaluated: TEST_LIMIT_MISSING"
    assert r["verdict"] == "not evaluated: TEST_LIMIT_MISSING"
    assert [w["code"] for w in r["warnings"]] == ["TEST_LIMIT_MISSING", "TEST_LIMIT_MISSING"]
    assert r["seat_test"]["seat_ratio"] > 0  # the numbers stand


def test_end_stops_withhold_the_damping_verdict():
    """±60 mm of platform motion drives the 0.31-damped seat into its 60 mm stops near resonance."""
    cfg = load_config(None, {"run.seat": "passive"})
    d = damping_test(cfg, 85.0, {"amplitude_m": 0.06, "f_hi_hz": 5.0, "points": 12, "refine": 4})
    codes = {f.code for f in d["findings"]}
    assert "END_STOP_CONTACT" in codes
    assert all(f.severity == "invalid" and f.invalidates == ("transmissibility",) for f in d["findings"]
               if f.code == "END_STOP_CONTACT")
    r = run_seat_test(cfg, CLASSES["EM5"], Limits(seat=1.0, damping=3.0), repeats=1, duration_s=20.0,
                      damping={"amplitude_m": 0.06, "f_hi_hz": 5.0, "points": 12, "refine": 4})
    assert r["damping_test"]["verdict"] == "not evaluated: END_STOP_CONTACT"
    with pytest.raises(ConfigError, match="above the rig's"):
        damping_test(cfg, 85.0, {"amplitude_m": 0.06})
    assert r["seat_test"]["verdict"] == "pass"
    assert not r["valid"]


def test_resonance_outside_the_band_is_refused_as_a_verdict():
    cfg = load_config(None, {"run.seat": "passive"})
    r = run_seat_test(cfg, CLASSES["EM5"], Limits(seat=1.0, damping=3.0), repeats=1, duration_s=20.0,
                      damping={"f_lo_hz": 3.0, "f_hi_hz": 8.0, "points": 8, "refine": 2})
    assert r["damping_test"]["verdict"] == "not evaluated: RESONANCE_AT_BAND_EDGE"


def test_class_file(tmp_path):
    f = tmp_path / "classes.yaml"
    f.write_text("source: my copy\nclasses:\n  EM5: {seat_limit: 0.8, damping_limit: 1.8}\n"
                 "  soil:\n    highpass: [4, 1.5]\n    lowpass: [2, 3.0]\n    a_rms: 1.2\n"
                 "    band_hz: [0.89, 17.78]\n    seat_limit: 0.9\n"
                 "  tab:\n    psd: [[0.5, 0.01], [2.0, 1.0], [20.0, 0.001]]\n    band_hz: [0.89, 17.78]\n")
    classes, limits = load_class_file(f)
    assert limits["EM5"] == Limits(0.8, 1.8, "my copy")
    assert limits["SOIL"].damping is None
    soil = resolve_class("soil", classes)
    assert soil.band_rms == pytest.approx(1.2)
    tab = resolve_class("TAB", classes)
    assert tab.psd(np.array([2.0]))[0] == pytest.approx(1.0)          # a table without a_rms: as written
    assert tab.psd(np.array([1.0]))[0] == pytest.approx(10 ** (-2 + 2 * math.log10(2) / math.log10(4)))
    assert resolve_class("EM5", classes) is CLASSES["EM5"]
    with pytest.raises(ConfigError, match="unknown input class"):
        resolve_class("EM10", classes)
    bad = tmp_path / "bad.yaml"
    bad.write_text("classes:\n  X: {highpass: [4, 1.5], a_rms: 1, band_hz: [1, 10], colour: red}\n")
    with pytest.raises(ConfigError, match="unknown key 'colour'"):
        load_class_file(bad)
    bad.write_text("classes:\n  X: {seat_limit: 1}\n")
    with pytest.raises(ConfigError, match="not a built-in class"):
        load_class_file(bad)


def test_cli_json_strict_and_a_calibrated_seat(tmp_path, capsys):
    seat = tmp_path / "seat.yaml"  # what `compactor calibrate --out` writes: plain overrides
    seat.write_text("seat:\n  passive:\n    k_s: 20000.0\n    c_s: 900.0\n")
    args = ["seattest", "--class", "EM5", "--config", str(seat), "--repeats", "1", "--duration", "20",
            "--damping-band", "0.5", "6", "--seat-limit", "1.0", "--damping-limit", "2.5", "--json"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    cfg = load_config(str(seat))
    k, c, m = float(cfg.seat.passive.k_s), float(cfg.seat.passive.c_s), float(cfg.seat.mass)
    assert d["seat_test"]["seat_ratio"] == pytest.approx(_analytic_seat(CLASSES["EM5"], k, c, m), rel=1e-2)
    assert d["verdict"] == "pass" and d["seat_test"]["limit_source"] == "command line"
    assert main([*args[:-5], "--json", "--strict"]) == 5   # no limits: TEST_LIMIT_MISSING is a finding
    capsys.readouterr()
    assert main(["seattest"]) == 2
    assert "--class" in capsys.readouterr().err
    assert main(["seattest", "--class", "EM5", "--seat-limit", "-1"]) == 2
    assert "--seat-limit" in capsys.readouterr().err


def test_controlled_seat_says_which_damping_test_it_got():
    cfg = load_config(None, {"run.seat": "sac+nss"})
    r = run_seat_test(cfg, CLASSES["EM5"], Limits(), repeats=1, duration_s=20.0,
                      damping={"f_lo_hz": 0.1, "points": 12, "refine": 4})
    assert any("5.5.3" in n for n in r["notes"])


def test_a_too_short_trial_withholds_the_seat_verdict():
    """A 4 s trial is shorter than the product's shortest evaluable record (10 τ = 10 s, docs/validity.md):
    its a_w, and so the SEAT, gets no verdict (RECORD_TOO_SHORT, said once for all trials), while the
    number stands and the same test at 20 s gives a verdict."""
    cfg = load_config(None, {"run.seat": "passive"})
    lim = Limits(seat=1.0, damping=2.5)
    dmp = {"points": 12, "refine": 4, "f_lo_hz": 0.5, "f_hi_hz": 6.0}
    short = run_seat_test(cfg, CLASSES["EM5"], lim, repeats=2, duration_s=4.0, damping=dmp)
    assert short["seat_test"]["verdict"] == "not evaluated: RECORD_TOO_SHORT"
    assert [w["code"] for w in short["warnings"]] == ["RECORD_TOO_SHORT"] and short["valid"] is False
    assert short["damping_test"]["verdict"] == "pass" and short["seat_test"]["seat_ratio"] > 0
    ok = run_seat_test(cfg, CLASSES["EM5"], lim, repeats=1, duration_s=20.0, damping=dmp)
    assert ok["seat_test"]["verdict"] == "pass" and ok["warnings"] == []


@pytest.mark.parametrize(("opt", "value", "hint"), [("--seat-limit", "90", "give 0.9 for 90 %"),
                                                     ("--damping-limit", "150", "give 1.5 for 150 %")])
def test_a_limit_given_as_a_percentage_is_refused(capsys, opt, value, hint):
    """A SEAT limit of 90 (meant as 90 %) would pass every seat (9000 %): refused, naming the ratio."""
    assert main(["seattest", "--class", "EM5", opt, value]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith(f"compactor seattest: error: {opt}: {value} cannot be")
    assert hint in err
