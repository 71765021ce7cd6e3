"""ISO 2631-1 clause-6 metrics on signals with known answers (docs/comfort.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from compactor_ros.comfort import ComfortAccumulator, comfort_class, evaluate, running_rms, weighting
from compactor_ros.comfort.metrics import a8
from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError

FS = 1000.0
CFG = load_config()


def _W(name: str, f: float) -> float:
    """|H| from the real form of ISO 2631-1 Annex A (docs/comfort.md), written out for Wk and Wd."""
    f1, f2 = 0.4, 100.0
    f3, f4, q4 = (12.5, 12.5, 0.63) if name == "Wk" else (2.0, 2.0, 0.63)
    h = np.sqrt(f**4 / (f**4 + f1**4)) * np.sqrt(f2**4 / (f**4 + f2**4))
    h *= np.sqrt((f**2 + f3**2) / f3**2) * np.sqrt(
        f4**4 * q4**2 / (f**4 * q4**2 + f**2 * f4**2 * (1 - 2 * q4**2) + f4**4 * q4**2))
    if name == "Wk":
        f5, q5, f6, q6 = 2.37, 0.91, 3.35, 0.91
        h *= (q6 / q5) * np.sqrt((f**4 * q5**2 + f**2 * f5**2 * (1 - 2 * q5**2) + f5**4 * q5**2)
                                 / (f**4 * q6**2 + f**2 * f6**2 * (1 - 2 * q6**2) + f6**4 * q6**2))
    return float(h)


def _sine(f: float, peak: float, T: float, fs: float = FS, phase: float = 0.0) -> np.ndarray:
    t = np.arange(round(T * fs)) / fs
    return peak * np.sin(2 * np.pi * f * t + phase)


SETTLE = 20.0


@pytest.mark.parametrize("f", [1.0, 2.5, 5.0, 8.0, 16.0, 31.5])
def test_sine_gives_a_w_equal_A_W(f: float) -> None:
    A = 0.8  # r.m.s.
    T = 60.0
    r = evaluate(_sine(f, A * math.sqrt(2), SETTLE + T), FS, cfg=CFG, settle_s=SETTLE)
    W = _W("Wk", f)
    assert r.samples == round(T * FS) and r.duration_s == pytest.approx(T)
    assert r.a_w == pytest.approx(A * W, rel=1e-4)
    assert r.a_rms == pytest.approx(A, rel=1e-6)
    assert r.crest_factor == pytest.approx(math.sqrt(2), rel=2e-3)
    # VDV closed form for an integer number of periods: (3/8)^¼·Â·W·T^¼
    assert r.vdv == pytest.approx((3 / 8) ** 0.25 * A * math.sqrt(2) * W * T**0.25, rel=1e-4)
    assert r.mtvv == pytest.approx(A * W, rel=2e-3)
    assert "steady state" in r.to_dict()["filter_start"]


def test_sine_from_rest_default() -> None:
    r = evaluate(_sine(5.0, 1.0, 60.0), FS, cfg=CFG)
    d = r.to_dict()
    assert d["filter_start"] == "rest"
    # from rest the start-up transient of the 0.4 Hz high-pass is part of the record: a_w within 0.2 %
    assert r.a_w == pytest.approx(_W("Wk", 5.0) / math.sqrt(2), rel=2e-3)


def test_gaussian_vdv_ratio_is_fourth_root_of_3() -> None:
    x = np.random.default_rng(7).standard_normal(round(140 * FS))
    x = signal.sosfilt(signal.butter(4, 40.0, fs=FS, output="sos"), x)
    r = evaluate(x, FS, cfg=CFG, settle_s=20.0)
    assert r.vdv_ratio == pytest.approx(3**0.25, rel=0.02)
    assert not r.to_dict()["vdv_ratio_exceeds_1_75"]


def test_a_w_from_psd_matches_time_domain() -> None:
    x = np.random.default_rng(8).standard_normal(round(130 * FS))
    x = signal.sosfilt(signal.butter(4, 60.0, fs=FS, output="sos"), x)
    r = evaluate(x, FS, cfg=CFG, settle_s=10.0)
    W = weighting("Wk").magnitude(r.psd.f)
    assert math.sqrt(np.sum(W**2 * r.psd.G) * r.psd.df) == pytest.approx(r.a_w, rel=0.02)


def test_running_rms_of_a_burst() -> None:
    # |a_w| = B constant for 0.5 s (< tau = 1 s): linear MTVV = B √(0.5/1); exponential B √(1 − e^(−0.5))
    B = 2.0
    aw = np.zeros(round(5 * FS))
    k = np.arange(round(0.5 * FS))
    aw[1000:1500] = B * np.where(k % 2 == 0, 1.0, -1.0)
    assert np.max(running_rms(aw, FS, 1.0, "linear")) == pytest.approx(B * math.sqrt(0.5), rel=1e-9)
    assert np.max(running_rms(aw, FS, 1.0, "exponential")) == pytest.approx(
        B * math.sqrt(1 - math.exp(-0.5)), rel=1e-3)
    # a burst longer than tau: linear running r.m.s. reaches B exactly, holds it for (length − tau)
    aw[1000:3500] = B
    lin = running_rms(aw, FS, 1.0, "linear")
    assert np.max(lin) == pytest.approx(B)
    assert np.count_nonzero(np.isclose(lin, B)) == 2500 - 1000 + 1


def test_sine_burst_mtvv_and_flags() -> None:
    f, A, T = 5.0, 1.0, 60.0
    x = np.zeros(round(T * FS))
    x[20000:24000] = _sine(f, A * math.sqrt(2), 4.0)  # 4 s burst, integer periods
    r = evaluate(x, FS, cfg=CFG)
    W = _W("Wk", f)
    assert r.mtvv == pytest.approx(A * W, rel=0.02)
    assert r.a_w == pytest.approx(A * W * math.sqrt(4 / 60), rel=0.01)
    d = r.to_dict()
    assert d["mtvv_ratio"] == pytest.approx(math.sqrt(15), rel=0.02)
    assert d["mtvv_ratio_exceeds_1_5"] and not d["basic_method_adequate"]


def test_shock_crest_factor_flag() -> None:
    x = 0.05 * np.random.default_rng(2).standard_normal(round(60 * FS))
    x[30000:30020] += 60.0  # a 20 ms shock
    d = evaluate(x, FS, cfg=CFG).to_dict()
    assert d["crest_factor"] > 9 and d["crest_factor_exceeds_9"]
    d2 = evaluate(_sine(5.0, 1.0, 60.0), FS, cfg=CFG).to_dict()
    assert not d2["crest_factor_exceeds_9"] and d2["basic_method_adequate"]


def test_mtvv_method_from_config() -> None:
    x = np.zeros(round(20 * FS))
    x[5000:5500] = _sine(10.0, 3.0, 0.5)
    cfg = CFG.with_overrides(["comfort.running_method=exponential"])
    r = evaluate(x, FS, cfg=cfg)
    assert r.mtvv == r.mtvv_exponential and r.mtvv_linear != r.mtvv_exponential
    assert r.to_dict()["mtvv_method"].startswith("exponential")


@pytest.mark.parametrize(("a_v", "text"), [
    (0.0, "not uncomfortable"), (0.3149, "not uncomfortable"), (0.315, "a little uncomfortable"),
    (0.6299, "a little uncomfortable"), (0.63, "fairly uncomfortable"), (0.999, "fairly uncomfortable"),
    (1.0, "uncomfortable"), (1.599, "uncomfortable"), (1.6, "very uncomfortable"),
    (2.499, "very uncomfortable"), (2.5, "extremely uncomfortable"), (10.0, "extremely uncomfortable"),
])
def test_comfort_class_boundaries(a_v: float, text: str) -> None:
    assert comfort_class(a_v) == text


def test_a8_and_health_zone() -> None:
    assert a8(0.5, 2.0) == pytest.approx(0.25)  # 0.5·√(2/8)
    assert a8(0.7, 8.0) == pytest.approx(0.7)
    aw_target = 0.7
    x = _sine(5.0, math.sqrt(2) * aw_target / _W("Wk", 5.0), SETTLE + 60.0)
    d = evaluate(x, FS, cfg=CFG, settle_s=SETTLE).to_dict()
    assert d["a8"] == pytest.approx(0.7, rel=1e-3) and d["exposure_hours"] == 8.0
    assert d["health_zone"] == "inside" and "guidance" in d["health_zone_source"]
    assert d["eu_action_exceeded"] and not d["eu_limit_exceeded"] and "2002/44/EC" in d["eu_source"]
    d1 = evaluate(x, FS, cfg=CFG, settle_s=SETTLE, exposure_hours=1.0).to_dict()
    assert d1["a8"] == pytest.approx(0.7 * math.sqrt(1 / 8), rel=1e-3) and d1["health_zone"] == "below"
    d24 = evaluate(3 * x, FS, cfg=CFG, settle_s=SETTLE, exposure_hours=8.0).to_dict()
    assert d24["health_zone"] == "above" and d24["eu_limit_exceeded"]
    assert d24["comfort"] == "very uncomfortable"  # a_v = 2.1 m/s²
    assert "non-overlapping" in d24["comfort_convention"]


def test_seat_value() -> None:
    fl = _sine(4.0, 1.0, SETTLE + 60) + _sine(12.0, 0.5, SETTLE + 60)
    seat = _sine(4.0, 0.6, SETTLE + 60) + _sine(12.0, 0.1, SETTLE + 60)  # transmissibility 0.6 and 0.2
    d = evaluate(seat, FS, floor=fl, cfg=CFG, settle_s=SETTLE).to_dict()
    w4, w12 = _W("Wk", 4.0), _W("Wk", 12.0)
    expect = 100 * math.sqrt((0.36 * w4**2 + 0.01 * w12**2) / (w4**2 + 0.25 * w12**2))
    assert d["seat_value"] == pytest.approx(expect, rel=1e-3) and d["seat_value_unit"] == "%"
    assert evaluate(seat, FS, cfg=CFG).to_dict()["seat_value"] is None


def test_vibration_total_value() -> None:
    T = SETTLE + 60
    z, x, y = _sine(5.0, 1.0, T), _sine(2.0, 0.8, T), _sine(1.0, 0.5, T)
    d = evaluate(z, FS, x=x, y=y, cfg=CFG, settle_s=SETTLE).to_dict()
    r2 = math.sqrt(2)
    awx, awy, awz = 0.8 * _W("Wd", 2.0) / r2, 0.5 * _W("Wd", 1.0) / r2, _W("Wk", 5.0) / r2
    assert d["a_wx"] == pytest.approx(awx, rel=1e-3)
    assert d["a_v"] == pytest.approx(math.sqrt(awx**2 + awy**2 + awz**2), rel=1e-3)
    assert d["a_v_health"] == pytest.approx(math.sqrt(1.96 * awx**2 + 1.96 * awy**2 + awz**2), rel=1e-3)
    assert d["a8"] == pytest.approx(max(1.4 * awx, 1.4 * awy, awz), rel=1e-3)  # EU: dominant axis


def _broadband(T: float, seed: int) -> np.ndarray:
    x = np.random.default_rng(seed).standard_normal(round(T * FS))
    return signal.sosfilt(signal.butter(2, [0.5, 60.0], btype="band", fs=FS, output="sos"), x)


def test_streaming_equals_offline() -> None:
    seat, floor = _broadband(60.0, 11), _broadband(60.0, 12) * 1.7
    off = evaluate(seat, FS, floor=floor, cfg=CFG).to_dict()
    acc = ComfortAccumulator(FS, cfg=CFG, with_floor=True)
    for a, b in zip(seat[:30000], floor[:30000], strict=True):
        acc.add(a, b)
    acc.add_block(seat[30000:], floor[30000:])
    on = acc.result().to_dict()
    for key in ("a_rms", "a_w", "vdv", "mtvv", "mtvv_exponential", "crest_factor", "seat_value", "a8",
                "psd_peak", "psd_peak_below_4hz"):
        assert on[key] == pytest.approx(off[key], rel=0.005), key
    assert on["psd_peak_hz"] == off["psd_peak_hz"] and on["samples"] == off["samples"]
    snap = acc.snapshot()
    for key in ("a_w", "vdv", "mtvv", "crest_factor", "seat_value"):
        assert snap[key] == pytest.approx(on[key], rel=1e-12)
    acc.reset()
    assert acc.snapshot()["samples"] == 0


def test_streaming_sine_matches_w() -> None:
    acc = ComfortAccumulator(FS, cfg=CFG)
    acc.add_block(_sine(8.0, math.sqrt(2), 60.0))
    r = acc.result()
    assert r.a_w == pytest.approx(_W("Wk", 8.0), rel=0.005)


def test_bad_inputs() -> None:
    with pytest.raises(ConfigError, match="NaN"):
        evaluate(np.array([0.0, np.nan, 1.0]), FS, cfg=CFG)
    with pytest.raises(ConfigError, match="floor"):
        evaluate(np.zeros(100), FS, floor=np.zeros(99), cfg=CFG)
    with pytest.raises(ConfigError, match="sample rate"):
        evaluate(np.zeros(100), 0.0, cfg=CFG)
    with pytest.raises(ConfigError):
        ComfortAccumulator(FS, cfg=CFG).result()
