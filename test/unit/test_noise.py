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


def test_stream_resampler_linear_is_exact_and_gap_gives_nan():
    from compactor_ros.sensing.noise import StreamResampler

    rng = np.random.default_rng(9)
    t = np.arange(2000) / 500.0 + rng.uniform(-4e-4, 4e-4, 2000)
    t[0] = 0.0
    x = 2.0 * t + 1.0
    x[1000:1010] = np.nan  # a dropout: the grid points around it are NaN, not bridged
    r = StreamResampler(500.0, max_gap_s=0.01)
    out = [p for ti, xi in zip(t, x, strict=True) for p in r.push(ti, xi)]
    k = np.array([p[0] for p in out])
    tk = np.array([p[1] for p in out])
    xk = np.array([p[2] for p in out])
    np.testing.assert_array_equal(k, np.arange(k.size))  # every grid point once, in order
    np.testing.assert_allclose(tk, k / 500.0, atol=1e-12)
    good = np.isfinite(xk)
    np.testing.assert_allclose(xk[good], 2.0 * tk[good] + 1.0, atol=1e-9)
    bad_t = tk[~good]
    assert bad_t.min() > t[999] - 1e-12 and bad_t.max() < t[1010] + 1e-12 and 8 <= bad_t.size <= 12
    assert r.push(t[-1], 0.0) == []  # a stamp that does not advance is ignored


def test_paired_resampler_on_jittered_streams():
    from compactor_ros.sensing.noise import PairedResampler

    rng = np.random.default_rng(10)
    f = 3.0
    w = 2 * np.pi * f
    ts = np.arange(5000) / 500.0 + rng.normal(0, 40e-6, 5000)
    tf = np.arange(5000) / 500.0 + 0.0007 + rng.normal(0, 40e-6, 5000)  # another clock phase
    pr = PairedResampler(500.0, max_gap_s=0.02)
    events = sorted([(t, 0, np.sin(w * t)) for t in ts] + [(t, 1, np.cos(w * t)) for t in tf])
    pairs = [p for t, i, x in events for p in pr.push(i, t, x)]
    tk = np.array([p[0] for p in pairs])
    assert np.all(np.diff(tk) == pytest.approx(1 / 500.0, abs=1e-9))
    assert len(pairs) > 4990
    h = max(np.max(np.diff(ts)), np.max(np.diff(tf)))
    err = (w * h) ** 2 / 8 * 1.01  # linear-interpolation bound for a unit sine, widest sample gap h
    assert np.max(np.abs([p[1] - np.sin(w * p[0]) for p in pairs])) < err
    assert np.max(np.abs([p[2] - np.cos(w * p[0]) for p in pairs])) < err


@pytest.mark.parametrize("sensor_hz", [500.0, 480.0])
def test_resampled_jittered_stream_gives_the_iso_metrics(sensor_hz):
    """Wall-clock metrics path: a jittered stream resampled onto a 500 Hz grid keeps a_w, VDV, MTVV.

    Measured: at 500 Hz with 80 µs jitter the resampled metrics are within 0.08 % (the jitter itself is
    harmless); a sensor that really runs at 480 Hz is within 0.42 % when resampled by its stamps, but
    1.6 % (a_w) and 2.6 % (VDV) off if its samples are taken as uniform 500 Hz.
    """
    from compactor_ros.comfort import evaluate
    from compactor_ros.sensing.noise import StreamResampler

    rng = np.random.default_rng(12)
    fine = np.arange(0, 60, 1 / 4000.0)
    sos = signal.butter(4, [0.5, 40.0], btype="band", fs=4000.0, output="sos")
    x = signal.sosfilt(sos, rng.normal(0, 6.0, fine.size))
    ts, ys = SensorModel(rate_hz=sensor_hz, jitter_s=80e-6).apply(fine, x, rng)
    r = StreamResampler(500.0, max_gap_s=0.01, t0=0.0)
    out = [p for ti, yi in zip(ts, ys, strict=True) for p in r.push(ti, yi)]
    tk = np.array([p[1] for p in out])
    grid = np.array([p[2] for p in out])
    assert np.all(np.isfinite(grid)) and grid.size > 29_990
    ideal = np.interp(tk, fine, x)  # what a perfectly clocked 500 Hz sensor would have read
    want, got = evaluate(ideal, 500.0).to_dict(), evaluate(grid, 500.0).to_dict()
    for key in ("a_w", "vdv", "mtvv"):
        assert got[key] == pytest.approx(want[key], rel=0.005), key
    if sensor_hz != 500.0:  # taking the raw samples as uniform 500 Hz would not do
        raw = evaluate(ys, 500.0).to_dict()
        assert abs(raw["vdv"] / want["vdv"] - 1) > 0.01
