"""Real-sensor model: statistics of noise, jitter, bias, saturation and dropouts against their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.sensing.estimator import DeflectionEstimator
from compactor_ros.sensing.faults import FaultKind, MonitorLimits, SensorMonitor
from compactor_ros.sensing.noise import (
    SensorModel,
    add_bias,
    add_dropouts,
    add_white_noise,
    jitter_stamps,
    resample,
    saturate,
)


def test_resample_grid_and_linear_exactness():
    t = np.linspace(0.0, 2.0, 2001)
    x = 3.0 * t - 1.0
    tn, xn = resample(t, x, 500.0)
    assert tn.size == 1001 and tn[0] == 0.0 and tn[-1] == pytest.approx(2.0)
    np.testing.assert_allclose(np.diff(tn), 1 / 500.0, rtol=1e-9)
    np.testing.assert_allclose(xn, 3.0 * tn - 1.0, atol=1e-12)
    with pytest.raises(ConfigError, match="rate_hz"):
        resample(t, x, 0.0)


def test_jitter_std_and_order():
    rng = np.random.default_rng(0)
    t = np.arange(200_000) / 500.0
    sigma = 50e-6
    tj = jitter_stamps(t, sigma, rng)
    d = tj - t
    assert np.std(d) == pytest.approx(sigma, rel=0.03)  # clipped at 3σ: std 0.986σ
    assert abs(np.mean(d)) < 5 * sigma / math.sqrt(t.size)
    assert np.all(np.diff(tj) > 0)
    # jitter far larger than the gap is clipped below half a gap: order preserved
    tj2 = jitter_stamps(t[:1000], 1.0, np.random.default_rng(1))
    assert np.all(np.diff(tj2) > 0) and np.max(np.abs(tj2 - t[:1000])) < 0.5 / 500.0


def test_white_noise_density_by_welch():
    rate, q = 500.0, 2e-3  # m/s²/√Hz
    y = add_white_noise(np.zeros(500_000), q, rate, np.random.default_rng(2))
    f, p = signal.welch(y, fs=rate, nperseg=4096)  # one-sided PSD
    band = (f > 1) & (f < 240)
    assert np.mean(p[band]) == pytest.approx(q**2, rel=0.02)
    assert np.std(y) == pytest.approx(q * math.sqrt(rate / 2), rel=0.01)


def test_bias_and_saturation():
    x = np.linspace(-20, 20, 401)
    assert np.mean(add_bias(x, 0.3)) == pytest.approx(0.3)
    y = saturate(x, 16.0)
    assert y.max() == 16.0 and y.min() == -16.0
    np.testing.assert_array_equal(y[np.abs(x) < 16], x[np.abs(x) < 16])
    assert np.isnan(saturate(np.array([np.nan]), 1.0)[0])
    with pytest.raises(ConfigError):
        saturate(x, 0.0)


def test_dropout_statistics():
    rate, n = 500.0, 1_000_000  # 2000 s
    y = add_dropouts(np.zeros(n), 2.0, 5, rate, np.random.default_rng(3))
    nan = np.isnan(y)
    starts = np.flatnonzero(np.diff(np.concatenate(([0], nan.astype(np.int8)))) == 1)
    # bursts per second (a Poisson count: ±3σ) and mean length (geometric, merged bursts rare at 2 %)
    assert starts.size / (n / rate) == pytest.approx(2.0, abs=3 * math.sqrt(4000) / 2000)
    assert nan.sum() / starts.size == pytest.approx(5.0, rel=0.06)


def test_seeded_reproducibility():
    m = SensorModel(rate_hz=500.0, jitter_s=20e-6, noise_density=1e-3, bias=0.02,
                    dropout_rate=0.5, dropout_len=3)
    t = np.linspace(0, 10, 20_001)
    x = np.sin(2 * np.pi * t)
    a = m.apply(t, x, np.random.default_rng(5))
    b = m.apply(t, x, np.random.default_rng(5))
    c = m.apply(t, x, np.random.default_rng(6))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_sensor_model_stream_properties():
    """500 Hz, 40 µs jitter, 1.5e-3 m/s²/√Hz, 0.05 m/s² bias, ±2 g, IMU offset +g."""
    g = load_config().gravity
    m = SensorModel(rate_hz=500.0, jitter_s=40e-6, noise_density=1.5e-3, bias=0.05,
                    saturation=2 * g, dropout_rate=0.0)
    t = np.linspace(0, 60, 600_001)
    x = 4.0 * np.sin(2 * np.pi * 1.0 * t) + 25.0 * (np.abs(t - 30) < 0.01)  # a shock beyond 2 g
    ts, y = m.apply(t, x, np.random.default_rng(8), offset=g)
    dt = np.diff(ts)
    assert ts.size == pytest.approx(60 * 500, abs=2)
    assert np.mean(dt) == pytest.approx(1 / 500, rel=1e-4)
    assert np.std(dt) == pytest.approx(math.sqrt(2) * 40e-6, rel=0.05)
    assert np.max(y) == 2 * g  # the shock saturates
    resid = y - (np.interp(ts, t, x) + g)
    keep = np.abs(ts - 30) > 0.02
    sem = 1.5e-3 * math.sqrt(250) / math.sqrt(keep.sum())
    assert np.mean(resid[keep]) == pytest.approx(0.05, abs=5 * sem)
    assert np.std(resid[keep]) == pytest.approx(1.5e-3 * math.sqrt(250), rel=0.03)


def test_monitor_counts_dropout_bursts():
    """Each NaN burst of the sensor model is one nonfinite episode of the monitor (bursts kept apart)."""
    m = SensorModel(rate_hz=500.0, noise_density=1e-2, dropout_rate=0.5, dropout_len=4)
    t = np.linspace(0, 100, 100_001)
    ts, y = m.apply(t, 9.81 + np.sin(t), np.random.default_rng(11))
    mon = SensorMonitor("/seat/imu", MonitorLimits(stale_after_s=0.1, saturation=math.inf, stuck_n=0,
                                                   recover_after_n=5))
    events = [ev for k in range(ts.size) if (ev := mon.feed(ts[k], y[k])[1]) is not None]
    nan = np.isnan(y)
    edges = np.diff(np.concatenate(([0], nan.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    # a burst opens a new episode only if the previous one recovered: >= recover_after_n good samples
    expected = 1 + int(np.sum(starts[1:] - ends[:-1] >= 5))
    assert starts.size > 30 and len(mon.episodes) == expected
    assert all(ep.kind is FaultKind.NONFINITE for ep in mon.episodes)
    assert len(events) == 2 * len(mon.episodes)
    # every NaN sample lies in an excluded interval
    assert mon.intervals.mask(ts)[nan].all()


def test_estimator_on_noisy_biased_jittered_stream():
    """Deflection from two 'real' accelerometers (independent noise, bias, jitter) at 500 Hz.

    The seat is at rest for the first 2 s; the estimator captures the relative bias over 1.5 s.
    """
    rng = np.random.default_rng(4)
    fs = 2000.0
    t = np.arange(0, 60, 1 / fs)
    f, E = 1.3, 0.008
    w = 2 * np.pi * f
    fade = np.clip((t - 2.0) / 2, 0, 1)
    e_true = E * fade * np.sin(w * (t - 2.0))
    a_floor = 2.0 * np.sin(2 * np.pi * 35 * t) * (t > 2.0)
    a_seat = a_floor + np.gradient(np.gradient(e_true, t), t)
    seat = SensorModel(rate_hz=500.0, jitter_s=40e-6, noise_density=1.5e-3, bias=0.04)
    floor = SensorModel(rate_hz=500.0, jitter_s=40e-6, noise_density=1.5e-3, bias=-0.03)
    ts, ys = seat.apply(t, a_seat, rng)
    tf, yf = floor.apply(t, a_floor, rng)
    n = min(ts.size, tf.size)
    results = {}
    for init_s in (0.0, 1.5):
        est = DeflectionEstimator(0.1, init_s=init_s)
        # the controller pairs each seat sample with the latest floor sample (independent jitter)
        e_hat, _ = est.estimate(ts[:n], ys[:n], yf[:n])
        s = ts[:n] > est.settle_s
        e_ref = np.interp(ts[:n], t, e_true)[s]
        err = np.sqrt(np.mean((e_hat[s] - e_ref) ** 2)) / np.sqrt(np.mean(e_ref**2))
        results[init_s] = (err, np.max(np.abs(e_hat)))
    err, peak = results[1.5]
    # clean case: the phase lead 2 f_c/f = 15 %; noise (2 × 1.5e-3 m/s²/√Hz) and the 35 Hz floor signal
    # sampled at independently jittered instants add low-frequency wander (measured total 28 %)
    assert err < 0.35
    assert peak < 1.5 * E
    # without the bias capture, the 0.07 m/s² relative bias is a step at start: transient ≈ b/ω_c²
    b_over_w2 = 0.07 / (2 * np.pi * 0.1) ** 2
    assert 0.2 * b_over_w2 < results[0.0][1] < 1.5 * b_over_w2
