"""ISO 2631-1 weightings against the standard's tables and the real-form magnitudes (docs/comfort.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from compactor_ros.comfort import weighting
from compactor_ros.comfort.stages import AVTransition, HighPass, LowPass, UpwardStep
from compactor_ros.comfort.weightings import PARAMETERS
from compactor_ros.errors import ConfigError

# ISO 2631-1 Table 3 as printed (factor x 1000), docs/comfort.md (weightings). Wd(10 Hz) = 212 is the
# documented misprint.
TABLE3 = [
    # f, Wk, Wd
    (0.5, "418", "853"), (0.63, "459", "944"), (0.8, "477", "992"), (1.0, "482", "1011"),
    (1.25, "484", "1008"), (1.6, "494", "968"), (2.0, "531", "890"), (2.5, "631", "776"),
    (3.15, "804", "642"), (4.0, "967", "512"), (5.0, "1039", "409"), (6.3, "1054", "323"),
    (8.0, "1036", "253"), (10.0, "988", None), (12.5, "902", "161"), (16.0, "768", "125"),
    (20.0, "636", "100"), (25.0, "513", "80.0"), (31.5, "405", "63.2"), (40.0, "314", "49.4"),
    (50.0, "246", "38.8"), (63.0, "186", "29.5"), (80.0, "132", "21.1"),
]


def _tol(printed: str) -> float:
    """max(0.15 %, 0.6 in the last printed digit), in units of the table (docs/comfort.md (weightings))."""
    last = 10.0 ** -(len(printed.split(".")[1])) if "." in printed else 1.0
    return max(0.0015 * float(printed), 0.6 * last)


@pytest.mark.parametrize(("f", "wk", "wd"), TABLE3)
def test_table3_printed_factors(f: float, wk: str, wd: str | None) -> None:
    assert abs(1000 * float(weighting("Wk").magnitude(f)) - float(wk)) <= _tol(wk)
    if wd is not None:  # Wd(10 Hz): misprint, never tested
        assert abs(1000 * float(weighting("Wd").magnitude(f)) - float(wd)) <= _tol(wd)


def test_wd_10hz_is_the_formula_value_not_the_misprint() -> None:
    # ISO 8041-1 Table B.3 prints 0.2017 at 10 Hz
    assert float(weighting("Wd").magnitude(10.0)) == pytest.approx(0.2017, abs=1e-4)


@pytest.mark.parametrize(("name", "f", "ref"), [
    ("Wk", 100 / (2 * math.pi), 0.7718), ("Wd", 100 / (2 * math.pi), 0.1261),
    ("Wc", 100 / (2 * math.pi), 0.5145), ("We", 100 / (2 * math.pi), 0.06287),
    ("Wj", 100 / (2 * math.pi), 1.019), ("Wf", 2.5 / (2 * math.pi), 0.3888),
])
def test_iso8041_reference_factors(name: str, f: float, ref: float) -> None:
    # 4 significant figures: half a unit in the 4th figure
    assert float(weighting(name).magnitude(f)) == pytest.approx(ref, rel=1e-3)


def _real_form(name: str, f: np.ndarray) -> np.ndarray:
    """|H| from the real-form magnitudes of ISO 2631-1 Annex A (written independently of stages.py)."""
    f1, f2, f3, f4, q4, f5, q5, f6, q6 = PARAMETERS[name]
    out = np.ones_like(f)
    if math.isfinite(f1):
        out *= np.sqrt(f**4 / (f**4 + f1**4))
    if math.isfinite(f2):
        out *= np.sqrt(f2**4 / (f**4 + f2**4))
    if math.isfinite(f4):
        num = 1.0 if math.isinf(f3) else np.sqrt((f**2 + f3**2) / f3**2)
        out *= num * np.sqrt(f4**4 * q4**2 / (f**4 * q4**2 + f**2 * f4**2 * (1 - 2 * q4**2) + f4**4 * q4**2))
    if math.isfinite(f5):
        out *= (q6 / q5) * np.sqrt((f**4 * q5**2 + f**2 * f5**2 * (1 - 2 * q5**2) + f5**4 * q5**2)
                                   / (f**4 * q6**2 + f**2 * f6**2 * (1 - 2 * q6**2) + f6**4 * q6**2))
    return out


@pytest.mark.parametrize("name", list(PARAMETERS))
def test_complex_response_matches_real_form(name: str) -> None:
    f = np.logspace(-2, 2.5, 300)
    np.testing.assert_allclose(weighting(name).magnitude(f), _real_form(name, f), rtol=1e-10)


def test_wk_upward_step_dc_gain() -> None:
    st = UpwardStep(2.37, 0.91, 3.35, 0.91)
    assert abs(st.response(1e-6)) == pytest.approx((2.37 / 3.35) ** 2, rel=1e-9)  # 0.5005
    assert abs(st.response(1e6)) == pytest.approx(1.0, rel=1e-6)


def test_absent_stages() -> None:
    assert [type(s) for s in weighting("Wj").stages()] == [HighPass, LowPass, UpwardStep]
    assert [type(s) for s in weighting("Wd").stages()] == [HighPass, LowPass, AVTransition]
    assert [type(s) for s in weighting("Wf").stages()] == [HighPass, LowPass, AVTransition, UpwardStep]


def test_unknown_weighting() -> None:
    with pytest.raises(ConfigError, match="Wx"):
        weighting("Wx")


def _digital_error(name: str, fs: float, f: np.ndarray, prewarp: bool = True) -> np.ndarray:
    w = weighting(name)
    _, h = signal.sosfreqz(w.sos(fs, prewarp), worN=f, fs=fs)
    return np.abs(h) / w.magnitude(f) - 1.0


@pytest.mark.parametrize("name", ["Wk", "Wd", "Wc", "We", "Wj"])
def test_digital_within_1pct_to_80hz_at_1khz(name: str) -> None:
    f = np.logspace(np.log10(0.5), np.log10(80.0), 400)
    err = _digital_error(name, 1000.0, f)
    assert np.max(np.abs(err)) < (0.008 if name == "Wj" else 0.002)
    assert np.max(np.abs(_digital_error(name, 2000.0, f))) < 0.002


def test_wf_digital_in_its_band() -> None:
    f = np.logspace(np.log10(0.05), np.log10(2.0), 200)
    assert np.max(np.abs(_digital_error("Wf", 100.0, f))) < 0.006
    assert np.max(np.abs(_digital_error("Wf", 1000.0, f))) < 1e-4


@pytest.mark.parametrize(("fs", "fmax", "expected"), [
    # plain bilinear transform, Wk, worst error up to fmax: docs/comfort.md (digital realisation) table
    # (derived there independently)
    (200.0, 16.0, -0.016), (200.0, 31.5, -0.087), (400.0, 31.5, -0.021), (400.0, 63.0, -0.109),
    (1000.0, 63.0, -0.017), (1000.0, 80.0, -0.034), (2000.0, 80.0, -0.008),
])
def test_plain_bilinear_error_matches_spec_table(fs: float, fmax: float, expected: float) -> None:
    f = np.linspace(0.5, fmax, 400)
    err = _digital_error("Wk", fs, f, prewarp=False)
    assert err[np.argmax(np.abs(err))] == pytest.approx(expected, abs=0.003)
    assert np.max(np.abs(err[f < 8.0])) < 0.001  # < 0.1 % below 8 Hz at every fs


def test_prewarped_behaviour_at_other_rates() -> None:
    """Documented in weightings.PREWARP_AV_LP_HZ: 500 Hz within 1 % to 80 Hz; 200 Hz 1.1 % to 16 Hz."""
    assert np.max(np.abs(_digital_error("Wk", 500.0, np.linspace(0.5, 80.0, 400)))) < 0.01
    assert np.max(np.abs(_digital_error("Wk", 400.0, np.linspace(0.5, 80.0, 400)))) < 0.025
    assert np.max(np.abs(_digital_error("Wk", 200.0, np.linspace(0.5, 16.0, 400)))) < 0.011
    assert np.max(np.abs(_digital_error("Wj", 1000.0, np.linspace(0.5, 80.0, 400)))) < 0.008


def test_stage_filter_equals_scipy_sosfilt() -> None:
    fs = 1000.0
    w = weighting("Wk")
    x = np.random.default_rng(3).standard_normal(3000)
    ref = signal.sosfilt(w.sos(fs), x)
    stages = w.stages(fs)
    out = np.empty_like(x)
    for i, v in enumerate(x):
        for st in stages:
            v = st.filter(v)
        out[i] = v
    np.testing.assert_allclose(out, ref, rtol=1e-9, atol=1e-12)
    for st in stages:
        st.reset()
        assert st.biquad.z1 == 0.0 and st.biquad.z2 == 0.0


@pytest.mark.parametrize("f", [1.0, 5.0, 16.0])
def test_streaming_sine_gain_is_w(f: float) -> None:
    fs = 1000.0
    t = np.arange(int(40 * fs)) / fs
    y = signal.sosfilt(weighting("Wk").sos(fs), np.sin(2 * np.pi * f * t))
    tail = y[int(20 * fs):]  # 20 s of warm-up discarded, integer number of periods left
    assert np.sqrt(2 * np.mean(tail**2)) == pytest.approx(_real_form("Wk", np.array([f]))[0], rel=0.002)
