"""Soil laws (docs/model.md: drum on soil, wheel-ground) against its tables, exponential solutions, a hop."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy.special import beta as beta_fn

from compactor_ros.config import load_config
from compactor_ros.model.soil import (
    bekker_force,
    bekker_sinkage,
    bekker_stiffness,
    drum_soil,
    drum_static,
)

# Table 5 [paper] and the tyre estimates (docs/model.md (wheel-ground)), written independently of the config.
K_ES, C_ES, K_PS = 12.5e6, 70000.0, 6.44e6
K_C, K_PHI, WIDTH, DIAM = 6940.0, 506000.0, 0.59, 1.6
K_TYRE = 500000.0


@pytest.mark.parametrize(
    ("n", "s0", "k_b", "k_series"),
    [  # docs/model.md (wheel-ground) static point table at W = 20.0 kN per wheel
        (0.5, 0.062, 322e3, 196e3),
        (0.7, 0.106, 227e3, 156e3),
        (0.9, 0.156, 180e3, 132e3),
        (1.1, 0.209, 153e3, 117e3),
    ],
)
def test_bekker_static_point_table(n: float, s0: float, k_b: float, k_series: float) -> None:
    W = 20.0e3
    s = bekker_sinkage(W, n, K_C, K_PHI, WIDTH, DIAM)
    assert s == pytest.approx(s0, abs=0.0006)
    assert bekker_force(s, n, K_C, K_PHI, WIDTH, DIAM) == pytest.approx(W, rel=1e-12)
    k = bekker_stiffness(s, n, K_C, K_PHI, WIDTH, DIAM)
    assert k == pytest.approx(k_b, abs=600.0)
    assert 1.0 / (1.0 / k + 1.0 / K_TYRE) == pytest.approx(k_series, abs=600.0)


def test_bekker_matches_wong_sinkage_formula_and_contact_arc_integral() -> None:
    # Wong (2001) eq. 2.? : z0 = [3W / ((3 - n)(k_c + b k_phi) sqrt(D))]^(2/(2n+1))
    n, W = 0.7, 20.0e3
    z0 = (3 * W / ((3 - n) * (K_C + WIDTH * K_PHI) * math.sqrt(DIAM))) ** (2 / (2 * n + 1))
    assert bekker_sinkage(W, n, K_C, K_PHI, WIDTH, DIAM) == pytest.approx(z0, rel=1e-12)
    # Integrating p = (k_c/b + k_phi) z^n over the arc with x² = D(z0 - z) gives the constant
    # (k_c + b k_phi) sqrt(D) B(n+1, 1/2)/2; Bekker's closed form replaces B(n+1,1/2)/2 by (3-n)/3.
    # Their ratio is 1.061 at n = 0.5 and 0.976 at n = 1.1: the textbook approximation, not a factor error
    # (a missing sqrt(D), b or 3/(3-n) would be off by 26 % or more).
    for nn, ratio in ((0.5, 1.061), (0.7, 1.049), (0.9, 1.017), (1.1, 0.976)):
        s = 0.1
        exact = (K_C + WIDTH * K_PHI) * math.sqrt(DIAM) * 0.5 * beta_fn(nn + 1, 0.5) * s ** (nn + 0.5)
        assert bekker_force(s, nn, K_C, K_PHI, WIDTH, DIAM) / exact == pytest.approx(ratio, abs=0.01)


@pytest.mark.parametrize("n", [0.5, 0.7, 1.1])
def test_bekker_stiffness_is_derivative(n: float) -> None:
    for s in (0.01, 0.05, 0.106, 0.2):
        h = 1e-7
        fp = bekker_force(s + h, n, K_C, K_PHI, WIDTH, DIAM)
        fd = fp - bekker_force(s - h, n, K_C, K_PHI, WIDTH, DIAM)
        assert bekker_stiffness(s, n, K_C, K_PHI, WIDTH, DIAM) == pytest.approx(fd / (2 * h), rel=1e-5)


def test_bekker_loss_of_contact() -> None:
    for s in (0.0, -1e-6, -0.1):
        assert bekker_force(s, 0.7, K_C, K_PHI, WIDTH, DIAM) == 0.0
        assert bekker_stiffness(s, 0.7, K_C, K_PHI, WIDTH, DIAM) == 0.0
    assert bekker_sinkage(0.0, 0.7, K_C, K_PHI, WIDTH, DIAM) == 0.0


def test_drum_static_sinkage_and_equilibrium() -> None:
    k_l = K_PS * K_ES / (K_PS + K_ES)
    assert k_l == pytest.approx(4.25e6, rel=2e-3)  # docs/model.md (drum on soil): k_L = eps k_es = 4.25 MN/m
    cfg = load_config()
    eps = cfg.soil.drum.epsilon
    assert k_l == pytest.approx(eps * K_ES, rel=0.005)
    for W in (83.9e3, 124.0e3):
        s0, de0 = drum_static(W, K_PS, K_ES)
        assert s0 == pytest.approx(W / k_l, rel=1e-12)
        assert de0 == pytest.approx(W / K_ES, rel=1e-12)
        # at rest: the series law carries W and the layer does not creep
        f, rate = drum_soil(s0, de0, K_PS, K_ES, C_ES)
        assert f == pytest.approx(W, rel=1e-12)
        assert abs(rate) < 1e-12
        # the elastic layer takes eps of the total compression (docs/model.md (drum on soil): 34 %)
        assert de0 / s0 == pytest.approx(eps, abs=0.005)
    # 1-D: the whole 124.0 kN on the drum sinks 29.2 mm
    assert drum_static(124.0e3, K_PS, K_ES)[0] == pytest.approx(0.0292, abs=1e-4)


def test_drum_hop_branch_when_total_force_tensile() -> None:
    de = 0.004
    for delta in (de, de - 1e-6, 0.0, -0.01):
        f, rate = drum_soil(delta, de, K_PS, K_ES, C_ES)
        assert f == 0.0
        assert rate == pytest.approx(-K_ES * de / C_ES, rel=1e-12)
    # force is continuous at lift-off: -> 0 as delta -> delta_e from above
    f, _ = drum_soil(de + 1e-12, de, K_PS, K_ES, C_ES)
    assert 0.0 < f < 1e-4
    # never tensile
    deltas = np.linspace(-0.02, 0.05, 701)
    assert min(drum_soil(d, de, K_PS, K_ES, C_ES)[0] for d in deltas) >= 0.0


def _euler_relax(delta: float, de0: float, dt: float, n: int) -> np.ndarray:
    out = np.empty(n + 1)
    out[0] = de0
    de = de0
    for i in range(n):
        de += dt * drum_soil(delta, de, K_PS, K_ES, C_ES)[1]
        out[i + 1] = de
    return out


def test_contact_relaxation_time_constant() -> None:
    tau = C_ES / (K_ES + K_PS)
    assert tau == pytest.approx(3.7e-3, abs=0.05e-3)  # docs/model.md (drum on soil)
    delta, de0 = 0.02, 0.005  # held total compression, layer initially short of its equilibrium
    de_inf = K_PS * delta / (K_ES + K_PS)
    dt, n = 1e-7, 200000  # 20 ms = 5.4 tau
    de = _euler_relax(delta, de0, dt, n)
    t = dt * np.arange(n + 1)
    exact = de_inf + (de0 - de_inf) * np.exp(-t / tau)
    np.testing.assert_allclose(de, exact, rtol=0, atol=1e-4 * abs(de0 - de_inf))
    # time constant fitted from the simulated decay
    dev = de - de_inf
    sel = (t > 0.2 * tau) & (t < 3 * tau)
    slope = np.polyfit(t[sel], np.log(dev[sel] / dev[0]), 1)[0]
    assert -1.0 / slope == pytest.approx(tau, rel=1e-4)


def test_hop_relaxation_time_constant() -> None:
    tau = C_ES / K_ES
    assert tau == pytest.approx(5.6e-3, abs=0.01e-3)  # docs/model.md (drum on soil)
    de0 = 0.003
    dt, n = 1e-7, 300000
    de = _euler_relax(-0.01, de0, dt, n)  # drum lifted off
    t = dt * np.arange(n + 1)
    np.testing.assert_allclose(de, de0 * np.exp(-t / tau), rtol=0, atol=1e-4 * de0)


@numba.njit(cache=True)
def _drum_on_soil(k_ps: float, k_es: float, c_es: float, mass: float, weight: float, f0: float,
                  omega: float, t_end: float, t_skip: float, dt: float) -> tuple[float, float, float]:
    """1-DOF drum (RK4): m z'' = F_g + F0 sin wt - W, total compression delta = s0 - z.

    The isolator-frame path above the drum is soft at 35 Hz (k_d = 7.8 MN/m << m_d w² = 212 MN/m), so its
    weight share is applied as a constant load W. Returns (min F_g, max F_g, hop time fraction).
    """
    k_l = k_ps * k_es / (k_ps + k_es)
    s0 = weight / k_l
    # start on the steady-state velocity of a free mass under the sine (avoids a drift transient)
    z, v, de = 0.0, -f0 / (mass * omega), weight / k_es
    n = int(t_end / dt)
    fmin, fmax, hop = 1e300, -1e300, 0
    for i in range(n):
        t = i * dt
        # RK4 on (z, v, de)
        f1, r1 = drum_soil(s0 - z, de, k_ps, k_es, c_es)
        a1 = (f1 + f0 * math.sin(omega * t) - weight) / mass
        f2, r2 = drum_soil(s0 - (z + 0.5 * dt * v), de + 0.5 * dt * r1, k_ps, k_es, c_es)
        a2 = (f2 + f0 * math.sin(omega * (t + 0.5 * dt)) - weight) / mass
        f3, r3 = drum_soil(s0 - (z + 0.5 * dt * (v + 0.5 * dt * a1)), de + 0.5 * dt * r2, k_ps, k_es, c_es)
        a3 = (f3 + f0 * math.sin(omega * (t + 0.5 * dt)) - weight) / mass
        f4, r4 = drum_soil(s0 - (z + dt * (v + 0.5 * dt * a2)), de + dt * r3, k_ps, k_es, c_es)
        a4 = (f4 + f0 * math.sin(omega * (t + dt)) - weight) / mass
        z += dt * (v + dt * (a1 + a2 + a3) / 6.0)
        v += dt * (a1 + 2 * a2 + 2 * a3 + a4) / 6.0
        de += dt * (r1 + 2 * r2 + 2 * r3 + r4) / 6.0
        if t > t_skip:  # after the start transient
            fmin = min(fmin, f1)
            fmax = max(fmax, f1)
            if f1 == 0.0:
                hop += 1
    return fmin, fmax, hop / (n - int(t_skip / dt))


def test_base_case_stays_in_contact_and_stiff_soil_hops() -> None:
    m_d, W = 4378.0, 83.9e3  # drum mass and static drum load (docs/model.md, static equilibrium)
    f0, w = 3.9 * (2 * math.pi * 35.0) ** 2, 2 * math.pi * 35.0  # m_e e w², docs/model.md (drum excitation)
    fmin, fmax, hop = _drum_on_soil(K_PS, K_ES, C_ES, m_d, W, f0, w, 4.0, 3.0, 2e-5)
    assert hop == 0.0 and fmin > 0.5 * W
    # linear steady state: complex soil stiffness K = k_ps (k_es + i w c_es)/(k_ps + k_es + i w c_es),
    # drum amplitude F0/|K - m w²|, soil force amplitude |K| x (docs/model.md (drum on soil): ~5 kN,
    # mass-controlled drum)
    kv = K_ES + 1j * w * C_ES
    k_soil = K_PS * kv / (K_PS + kv)
    f_amp = abs(k_soil) * f0 / abs(k_soil - m_d * w**2)
    assert f_amp == pytest.approx(4.8e3, rel=0.05)
    assert 0.5 * (fmax - fmin) == pytest.approx(f_amp, rel=0.02)  # slow 5 Hz transient: 0.6 % left at 3 s
    # a soil 15x stiffer (k_L ~ 64 MN/m) decouples: hop during part of each cycle, force stays >= 0
    fmin, fmax, hop = _drum_on_soil(15 * K_PS, 15 * K_ES, C_ES, m_d, W, f0, w, 2.0, 1.0, 2e-5)
    assert fmin == 0.0 and 0.02 < hop < 0.8
    assert fmax > 2 * W
