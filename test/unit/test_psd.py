"""Welch PSD checks with known answers (docs/comfort.md (Welch PSD))."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from compactor_ros.comfort import StreamingWelch, peak, peak_below, welch_psd

FS = 1000.0


def _sine(f: float, rms: float = 1.0, T: float = 60.0, fs: float = FS) -> np.ndarray:
    t = np.arange(round(T * fs)) / fs
    return rms * np.sqrt(2.0) * np.sin(2 * np.pi * f * t)


def test_parseval_sine() -> None:
    p = welch_psd(_sine(2.0), FS)
    assert p.df == pytest.approx(0.1)
    assert np.sum(p.G) * p.df == pytest.approx(1.0, rel=1e-3)


def test_parseval_noise() -> None:
    x = np.random.default_rng(0).standard_normal(round(60 * FS)) * 0.7
    p = welch_psd(x, FS)
    assert np.sum(p.G) * p.df == pytest.approx(np.var(x), rel=0.01)


def test_bin_centred_sine_peak() -> None:
    p = welch_psd(_sine(2.0), FS)
    f, g = peak(p.f, p.G)
    assert f == pytest.approx(2.0)
    assert g == pytest.approx(1.0 / (1.5 * 0.1), rel=1e-3)  # A²/(1.5 Δf) = 6.667 m² s⁻³
    fl, gl = peak_below(p.f, p.G, 4.0)
    assert (fl, gl) == pytest.approx((2.0, g))


def test_half_bin_scalloping() -> None:
    _, g = peak(*_fg(welch_psd(_sine(2.05), FS)))
    assert g == pytest.approx(4.80, rel=0.01)  # −1.42 dB Hann scalloping


def _fg(p):
    return p.f, p.G


def test_5hz_does_not_count_below_4hz() -> None:
    x = _sine(5.0, 1.0) + _sine(1.5, 0.1)
    p = welch_psd(x, FS)
    assert peak(p.f, p.G)[0] == pytest.approx(5.0)
    f, g = peak_below(p.f, p.G, 4.0)
    assert f == pytest.approx(1.5)
    assert g == pytest.approx(0.01 / 0.15, rel=1e-3)


def test_4hz_itself_is_excluded() -> None:
    p = welch_psd(_sine(4.0, 1.0), FS)
    f, g = peak_below(p.f, p.G, 4.0)
    # the 4 Hz bin is excluded; the next bin holds the Hann leakage, 1/2 in amplitude, 1/4 in power
    assert f == pytest.approx(3.9)
    assert g == pytest.approx(0.25 / 0.15, rel=1e-3)


@pytest.mark.parametrize(("T", "avg"), [(60.0, 11), (120.0, 23)])
def test_number_of_averages(T: float, avg: int) -> None:
    p = welch_psd(np.zeros(round(T * 100.0)), 100.0)
    assert p.averages == avg
    assert p.describe()["averages"] == avg and p.describe()["df_hz"] == pytest.approx(0.1)


def test_streaming_welch_equals_scipy() -> None:
    x = np.random.default_rng(1).standard_normal(round(37.3 * 200.0))
    sw = StreamingWelch(200.0)
    i = 0
    for size in [1, 7, 999, 3, 2500, 5]:
        sw.add_block(x[i:i + size])
        i += size
    sw.add_block(x[i:])
    f_ref, g_ref = signal.welch(x, 200.0, window="hann", nperseg=2000, noverlap=1000, detrend="constant")
    r = sw.result()
    np.testing.assert_allclose(r.f, f_ref)
    np.testing.assert_allclose(r.G, g_ref, rtol=1e-12)
    assert r.averages == (x.size - 1000) // 1000


def test_short_record_uses_one_segment() -> None:
    x = _sine(2.0, T=4.0)
    p = welch_psd(x, FS)
    assert p.nperseg == x.size and p.averages == 1
    sw = StreamingWelch(FS)
    sw.add_block(x)
    np.testing.assert_allclose(sw.result().G, p.G)
