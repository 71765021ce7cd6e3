"""ISO 8608 terrain (docs/model.md, terrain): spectrum level, band variance, Welch PSD, seeds, wheel delay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.model.terrain import (
    ISO8608_GD0,
    TerrainTracks,
    interp_track,
    make_tracks,
    road_psd,
)

V0 = 4.0 / 3.6  # 4 km/h [m/s]
L = 2.86  # wheelbase l5 + l6 + l8 [m], docs/model.md (geometry)


def _cfg(**over: object):
    over.setdefault("envelope_length", 0.0)  # the raw ISO 8608 profile unless a test asks for envelopment
    return load_config(overrides={f"terrain.{k}": v for k, v in over.items()})


def test_class_levels_are_geometric_means_of_the_class_limits() -> None:
    # ISO 8608 Table 1: class limits of G_d(n0) in 1e-6 m³; A has no lower limit (upper 32),
    # H no upper (lower 131072); each class spans a factor 4.
    limits = {"B": (32, 128), "C": (128, 512), "D": (512, 2048), "E": (2048, 8192),
              "F": (8192, 32768), "G": (32768, 131072)}
    for cls, (lo, hi) in limits.items():
        assert ISO8608_GD0[cls] == pytest.approx(math.sqrt(lo * hi) * 1e-6, rel=1e-12)
    assert ISO8608_GD0["A"] == pytest.approx(math.sqrt(8 * 32) * 1e-6)
    assert ISO8608_GD0["H"] == pytest.approx(math.sqrt(131072 * 524288) * 1e-6)
    assert ISO8608_GD0["D"] == pytest.approx(1024e-6)  # docs/model.md (terrain)


def test_road_psd_power_law() -> None:
    n = np.array([0.05, 0.1, 0.2, 1.0, 10.0])
    g = road_psd(n, "D")
    np.testing.assert_allclose(g, 1024e-6 * (n / 0.1) ** -2.0, rtol=1e-14)
    assert road_psd(0.1, "C", waviness=2.5) == pytest.approx(256e-6)
    with pytest.raises(ConfigError, match="iso_class"):
        road_psd(1.0, "Z")


def _analytic_band_var(g0: float, n_lo: float, n_hi: float, w: float = 2.0) -> float:
    return g0 * 0.1**w * (n_hi ** (1 - w) - n_lo ** (1 - w)) / (1 - w)


@pytest.mark.parametrize("cls", ["A", "D", "H"])
def test_profile_variance_equals_band_integral(cls: str) -> None:
    tr = make_tracks(_cfg(iso_class=cls, period_m=80.0), 3, 80.0, V0, L)
    # band fixed for the slowest speed served, 1.1 f_max / v_band with v_band = 1 km/h (docs/model.md
    # (terrain))
    assert tr.n_hi == pytest.approx(1.1 * 10.0 / (1.0 / 3.6))
    expected = _analytic_band_var(ISO8608_GD0[cls], 0.011, tr.n_hi)
    # one period holds whole periods of every harmonic, so the mean square is Σ A²/2 exactly (Parseval)
    np.testing.assert_allclose(np.mean(tr.period_q**2, axis=1), expected, rtol=1e-9)
    if cls == "D":
        assert math.sqrt(expected) == pytest.approx(0.030, abs=0.001)  # docs/model.md (terrain): ≈ 30 mm


def test_harmonic_amplitudes_follow_sqrt_2_G_dn() -> None:
    tr = make_tracks(_cfg(period_m=300.0), 5, 200.0, V0, L)
    n_pts = tr.period_q.shape[1]
    spec = np.fft.rfft(tr.period_q[0])
    amp = 2.0 * np.abs(spec) / n_pts
    n = np.arange(spec.size) / (n_pts * tr.dx)
    assert tr.dn == pytest.approx(1.0 / (n_pts * tr.dx))
    assert tr.dn <= 1.0 / (200.0 + L)  # no repeat within the run (docs/model.md, terrain)
    inner = (n > 0.011 + tr.dn) & (n < tr.n_hi - tr.dn)
    # each bin carries its band's variance: A²/2 = ∫_{n-Δn/2}^{n+Δn/2} G dn = G0 n0² [1/n_a - 1/n_b] (w = 2)
    na, nb = n[inner] - 0.5 * tr.dn, n[inner] + 0.5 * tr.dn
    np.testing.assert_allclose(amp[inner], np.sqrt(2.0 * 1024e-6 * 0.01 * (1 / na - 1 / nb)), rtol=1e-9)
    # docs/model.md (terrain): A = sqrt(2 G(n) Δn) is the midpoint rule: 0.125/k² relative at bin k, < 0.2 %
    # for k >= 10
    far = inner & (n > 10 * tr.dn)
    np.testing.assert_allclose(amp[far], np.sqrt(2.0 * road_psd(n[far], "D") * tr.dn), rtol=2e-3)
    # nothing outside the band
    outside = (n < 0.011 - tr.dn) | (n > tr.n_hi + tr.dn)
    assert np.max(amp[outside]) < 1e-12 * np.max(amp)


def _welch_ratio(q: np.ndarray, dx: float, cls: str, nperseg: int, band: tuple[float, float]):
    n, p = welch(q, fs=1.0 / dx, window="hann", nperseg=nperseg, noverlap=nperseg // 2, detrend=False)
    sel = (n >= band[0]) & (n <= band[1])
    k_avg = (q.size - nperseg) // (nperseg // 2) + 1
    return n[sel], p[sel] / road_psd(n[sel], cls), k_avg


@pytest.mark.parametrize("cls", ["A", "D"])
def test_welch_psd_matches_class_harmonic(cls: str) -> None:
    tr = make_tracks(_cfg(iso_class=cls), 11, 3000.0, V0, L)
    nperseg = 2**14  # 164 m segments, Δn = 0.0061 cycle/m
    n, ratio, k = _welch_ratio(tr.q[0], tr.dx, cls, nperseg, (0.1, 8.0))
    # Hann, 50 % overlap: ≈ 1.9 K degrees of freedom per bin → relative s.d. sqrt(2/(1.9 K)) ≈ 0.15 for K = 36
    sd = math.sqrt(2.0 / (1.9 * k))
    assert k >= 30
    assert abs(np.median(ratio) - 1.0) < 0.05
    # octave-band means: m bins each, correlated pairs (Hann) → s.d. ≈ sd·sqrt(2/m); 4 s.d. + 1 % leakage bias
    for lo in (0.1, 0.2, 0.4, 0.8, 1.6, 3.2):
        r = ratio[(n >= lo) & (n < 2 * lo)]
        assert abs(r.mean() - 1.0) < 4.0 * sd * math.sqrt(2.0 / r.size) + 0.01, (lo, r.mean())
    # bins outside 4 s.d.: rare
    assert np.mean(np.abs(ratio - 1.0) > 4 * sd) < 0.01


def test_filtered_noise_psd_level_no_sqrt2_pitfall() -> None:
    tr = make_tracks(_cfg(method="filtered_noise"), 2, 3000.0, V0, L)
    nperseg = 2**14
    n, p = welch(tr.q[1], fs=1.0 / tr.dx, window="hann", nperseg=nperseg, noverlap=nperseg // 2,
                 detrend=False)
    sel = (n >= 0.1) & (n <= 5.0)
    n, p = n[sel], p[sel]
    # continuous first-order spectrum G0 n0² / (n² + n00²) (docs/model.md (terrain)), → G_d(n) for n >> n00
    g = 1024e-6 * 0.1**2 / (n**2 + 0.011**2)
    ratio = p / g
    k = (tr.q.shape[1] - nperseg) // (nperseg // 2) + 1
    sd = math.sqrt(2.0 / (1.9 * k))
    # a doubled (√2 in the gain) or halved level would give a mean ratio of 2 or 0.5
    assert abs(ratio.mean() - 1.0) < 4.0 * sd * math.sqrt(2.0 / ratio.size) + 0.01
    np.testing.assert_allclose(np.median(p / road_psd(n, "D")), 1.0, atol=0.06)
    # stationary from the first point: variance π n0² G0 / (2 n00) (one-sided unit noise)
    var = math.pi * 0.1**2 * 1024e-6 / (2 * 0.011)
    assert np.var(tr.q[0][:1000]) < 10 * var  # no start transient blow-up
    # correlation length 1/(2π n00) = 14.5 m → ~200 independent stretches in 3000 m: ±15 %
    assert np.mean(tr.q**2) == pytest.approx(var, rel=0.2)


def test_same_seed_bit_identical_different_seed_different() -> None:
    cfg = _cfg()
    a = make_tracks(cfg, 42, 50.0, V0, L)
    b = make_tracks(cfg, 42, 50.0, V0, L)
    c = make_tracks(cfg, 43, 50.0, V0, L)
    assert np.array_equal(a.q, b.q)
    assert not np.allclose(a.q, c.q)
    fa = make_tracks(_cfg(method="filtered_noise"), 42, 50.0, V0, L)
    fb = make_tracks(_cfg(method="filtered_noise"), 42, 50.0, V0, L)
    assert np.array_equal(fa.q, fb.q)


def test_tracks_independent_or_identical() -> None:
    ind = make_tracks(_cfg(tracks="independent"), 7, 500.0, V0, L)
    r = np.corrcoef(ind.q[0], ind.q[1])[0, 1]
    assert abs(r) < 0.3  # ~10 independent long-wavelength stretches in 500 m
    assert not np.allclose(ind.q[0], ind.q[1])
    same = make_tracks(_cfg(tracks="identical"), 7, 500.0, V0, L)
    assert np.array_equal(same.q[0], same.q[1])
    assert np.array_equal(same.q[0], ind.q[0])  # track 0 uses the same child stream either way


def test_grid_covers_rear_wheels_from_t0_and_the_run() -> None:
    length = V0 * 70.0
    tr = make_tracks(_cfg(), 0, length, V0, L)
    assert tr.x0 == pytest.approx(-L)
    assert tr.x_end >= length
    assert tr.q.flags.writeable is False


def test_rear_wheel_sees_drum_track_delayed_by_L_over_v0() -> None:
    tr = make_tracks(_cfg(), 9, V0 * 20.0, V0, L)
    dt = 1e-3
    t = np.arange(0.0, 20.0, dt)
    drum = np.array([interp_track(tr.q[0], tr.x0, tr.dx, V0 * ti) for ti in t])
    wheel = np.array([interp_track(tr.q[0], tr.x0, tr.dx, V0 * ti - L) for ti in t])
    delay = L / V0
    assert delay == pytest.approx(2.57, abs=0.01)  # docs/model.md (terrain) at 4 km/h
    # drum signal delayed by L/v0, evaluated at the same instants
    drum_delayed = np.array([interp_track(tr.q[0], tr.x0, tr.dx, V0 * (ti - delay)) for ti in t])
    np.testing.assert_allclose(wheel, drum_delayed, atol=1e-12)
    # and sample-shifted: for a delay that is a whole number of samples the sequences coincide
    k = 1234
    tr2 = make_tracks(_cfg(), 9, V0 * 20.0, V0, V0 * k * dt)
    d2 = np.array([interp_track(tr2.q[1], tr2.x0, tr2.dx, V0 * ti) for ti in t])
    w2 = np.array([interp_track(tr2.q[1], tr2.x0, tr2.dx, V0 * ti - V0 * k * dt) for ti in t])
    np.testing.assert_allclose(w2[k:], d2[:-k], atol=1e-12)
    # the wheel has genuine input from t = 0 (not the held end value)
    assert np.std(wheel[: int(delay / dt)]) > 0.1 * np.std(drum)


def test_interp_track_matches_numpy_interp() -> None:
    tr = make_tracks(_cfg(), 1, 30.0, V0, L)
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(tr.x0 - 1.0, tr.x_end + 1.0, 500), [tr.x0, tr.x_end]])
    got = np.array([interp_track(tr.q[1], tr.x0, tr.dx, xi) for xi in x])
    np.testing.assert_allclose(got, np.interp(x, tr.x, tr.q[1]), rtol=0, atol=1e-13)
    np.testing.assert_allclose(tr.height(1, x), np.interp(x, tr.x, tr.q[1]), rtol=0, atol=0)
    # grid points are reproduced exactly
    assert interp_track(tr.q[0], tr.x0, tr.dx, tr.x0 + 17 * tr.dx) == pytest.approx(tr.q[0][17], abs=1e-15)


def test_envelope_moving_average_transfer() -> None:
    base = make_tracks(_cfg(period_m=100.0), 4, 100.0, V0, L)
    env = make_tracks(_cfg(envelope_length=0.2, period_m=100.0), 4, 100.0, V0, L)
    m = 20  # 0.2 m / 0.01 m
    n_pts = base.period_q.shape[1]
    n = np.arange(n_pts // 2 + 1) / (n_pts * base.dx)
    hb, he = np.fft.rfft(base.period_q[0]), np.fft.rfft(env.period_q[0])
    sel = np.abs(hb) > 1e-9 * np.abs(hb).max()
    # circular moving average of m points: |H| = |sin(π n m dx) / (m sin(π n dx))|
    h_exact = np.abs(np.sin(np.pi * n * m * base.dx) / (m * np.sin(np.pi * n * base.dx) + 1e-300))
    np.testing.assert_allclose(np.abs(he[sel]) / np.abs(hb[sel]), h_exact[sel], rtol=1e-6, atol=1e-9)


def test_bad_terrain_inputs() -> None:
    with pytest.raises(ConfigError, match=r"terrain\.dx"):
        make_tracks(_cfg(), 0, 10.0, 0.5 / 3.6, L)  # 79 cycle/m needed at 0.5 km/h, dx = 0.01 resolves 50
    with pytest.raises(ConfigError, match=r"terrain\.waviness"):
        make_tracks(_cfg(method="filtered_noise", waviness=2.5), 0, 10.0, V0, L)
    tr = make_tracks(_cfg(dx=0.005), 0, 10.0, 0.5 / 3.6, L)
    assert isinstance(tr, TerrainTracks) and tr.dx == 0.005


def test_road_is_independent_of_run_length_and_speed() -> None:
    # the same seed gives the same road as a function of x: a longer run extends it, a faster run (at or
    # above terrain.band_speed_kmh) samples the same heights at the same places (docs/model.md, terrain)
    cfg = _cfg(envelope_length=0.3)
    short = make_tracks(cfg, 8, V0 * 40.0, V0, L)
    long = make_tracks(cfg, 8, V0 * 70.0, V0, L)
    n = short.n_points
    assert short.x0 == long.x0 and long.n_points > n
    assert np.array_equal(short.q, long.q[:, :n])  # bit-for-bit
    for kmh in (1.0, 2.5, 6.0):
        other = make_tracks(cfg, 8, V0 * 70.0, kmh / 3.6, L)
        m = min(other.n_points, long.n_points)
        assert np.array_equal(other.q[:, :m], long.q[:, :m]), kmh
    # the periodic road: x and x + period give the same height; the grid is anchored at x = 0, not at -L
    per = long.period_q.shape[1] * long.dx
    x = np.linspace(0.0, 50.0, 777)
    np.testing.assert_allclose(long.height(0, x), np.interp(x + per, *_periodic(long, 0)), atol=1e-15)
    other_l = make_tracks(cfg, 8, V0 * 70.0, V0, 3.5)
    np.testing.assert_allclose(other_l.height(1, x), long.height(1, x), rtol=0, atol=1e-15)  # grid rounding
    # filtered noise is generated sequentially: a longer run extends the same sequence
    fs, fl = (make_tracks(_cfg(method="filtered_noise"), 8, V0 * d, V0, L) for d in (40.0, 70.0))
    assert np.array_equal(fs.q[:, : fs.n_points - 30], fl.q[:, : fs.n_points - 30])


def _periodic(tr: TerrainTracks, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Two periods of track j as (x, q) on x in [0, 2 period)."""
    n = tr.period_q.shape[1]
    x = np.arange(2 * n) * tr.dx
    return x, np.concatenate([tr.period_q[j], tr.period_q[j]])


def test_moving_average_is_scipys_uniform_filter_to_the_last_bit() -> None:
    from scipy.ndimage import uniform_filter1d

    from compactor_ros.model.terrain import moving_average

    x = np.random.default_rng(6).standard_normal((2, 4001)) * 0.01
    for size in (1, 2, 3, 8, 29, 30):
        for mode in ("wrap", "nearest"):
            assert np.array_equal(moving_average(x, size, mode), uniform_filter1d(x, size, axis=1, mode=mode))
