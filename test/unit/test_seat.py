"""Seat element laws (docs/model.md, seat) against the NSS geometry of eqs. 15-16, energy and its tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError, ModelError
from compactor_ros.model.seat import (
    end_stop_force,
    nss_force,
    nss_static_equilibrium,
    nss_stiffness,
    seat_force,
    seat_params,
)

# Table 7 [paper], written here independently of the config so the test does not share the code's inputs.
A, ALPHA, BETA1, BETA2, K_S = 0.286, 0.63, 0.73, 1.17, 5800.0
B = A / BETA2
C = BETA1 * B
K_N = ALPHA * K_S
Z0 = math.sqrt(C**2 - (A - B) ** 2)  # eq. 16
G = 9.81


def _geometry_force(Z: np.ndarray) -> np.ndarray:
    """Eq. 15 restoring force F_R = k_s Z + 2 k_n (b - x)(Z0 - Z)/(a - x), x from eq. 16."""
    x = A - np.sqrt(C**2 - (Z0 - Z) ** 2)
    return K_S * Z + 2.0 * K_N * (B - x) * (Z0 - Z) / (A - x)


def _horizontal_spring_energy(u: np.ndarray) -> np.ndarray:
    """Potential energy of the two horizontal springs, free length b, length x = a - sqrt(c² - u²)."""
    x = A - np.sqrt(C**2 - u**2)
    return 2.0 * 0.5 * K_N * (B - x) ** 2


def test_derived_geometry_matches_spec() -> None:
    p = seat_params(load_config(), "nss")
    # docs/model.md (NSS seat) [derived]: b = 0.2444 m, c = 0.1784 m, k_n = 3654 N/m, Z0 = 0.1735 m
    assert p.b == pytest.approx(0.2444, abs=1e-4)
    assert p.c == pytest.approx(0.1784, abs=1e-4)
    assert p.k_n == pytest.approx(3654.0, abs=0.5)
    assert p.Z0 == pytest.approx(0.1735, abs=1e-4)
    # springs pre-compressed by b - (a - c) = 0.137 m at the bar-horizontal point
    assert p.b - (p.a - p.c) == pytest.approx(0.137, abs=1e-3)


def test_nss_force_equals_eq15_geometry() -> None:
    # u = Z0 - Z; the NSS part of F_R is F_R - k_s Z
    u = np.linspace(-0.99 * C, 0.99 * C, 397)
    Z = Z0 - u
    expected = _geometry_force(Z) - K_S * Z
    got = np.array([nss_force(ui, K_S, ALPHA, BETA1, BETA2, B) for ui in u])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_nss_force_is_minus_gradient_of_spring_energy() -> None:
    # Virtual work: the vertical force of the horizontal springs on the seat is -dV/du (upward positive).
    u = np.linspace(-0.17, 0.17, 69)
    h = 1e-6
    expected = -(_horizontal_spring_energy(u + h) - _horizontal_spring_energy(u - h)) / (2 * h)
    got = np.array([nss_force(ui, K_S, ALPHA, BETA1, BETA2, B) for ui in u])
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-6)
    # negative stiffness: it pushes away from the bar-horizontal point
    assert np.all(got[u > 0] > 0) and np.all(got[u < 0] < 0)


def test_design_point_stiffness_is_194() -> None:
    k0 = K_S * (1.0 - 2.0 * ALPHA * (1.0 - (BETA2 - 1.0) / BETA1))
    assert k0 == pytest.approx(194.0, abs=0.5)  # docs/model.md (NSS seat)
    assert nss_stiffness(0.0, K_S, ALPHA, BETA1, BETA2, B) == pytest.approx(k0, rel=1e-12)
    assert seat_params(load_config(), "nss").k_tan == pytest.approx(194.0, abs=0.5)


@pytest.mark.parametrize("u", [-0.17, -0.12, -0.05, 0.0, 0.03, 0.096, 0.15, 0.175])
def test_nss_stiffness_is_derivative_of_spring_force(u: float) -> None:
    def net(v: float) -> float:
        return K_S * v - nss_force(v, K_S, ALPHA, BETA1, BETA2, B)

    h = 1e-7
    fd = (net(u + h) - net(u - h)) / (2 * h)
    assert nss_stiffness(u, K_S, ALPHA, BETA1, BETA2, B) == pytest.approx(fd, rel=1e-5, abs=1e-2)


@pytest.mark.parametrize(
    ("mass", "u_eq", "k_tan", "tol_k"),
    [  # docs/model.md (NSS seat) table, m_adj = 85 kg
        (80.0, 0.096, 1300.0, 60.0),
        (90.0, -0.096, 1300.0, 60.0),
        (70.0, 0.135, 4600.0, 60.0),
        (100.0, -0.135, 4600.0, 60.0),
        (60.0, 0.150, 9200.0, 60.0),
        (110.0, -0.150, 9200.0, 60.0),
    ],
)
def test_static_equilibrium_fixed_preload(mass: float, u_eq: float, k_tan: float, tol_k: float) -> None:
    u = nss_static_equilibrium(mass, 85.0, G, K_S, ALPHA, BETA1, BETA2, B)
    assert u == pytest.approx(u_eq, abs=1e-3)
    assert abs(u) < C
    # equilibrium of the geometric (eq. 15) force: F_R + P0 - k_s Z0 = m_s g, with P0 = m_adj g
    Z = Z0 - u
    assert _geometry_force(np.array([Z]))[0] - K_S * Z0 + 85.0 * G == pytest.approx(mass * G, rel=1e-9)
    assert nss_stiffness(u, K_S, ALPHA, BETA1, BETA2, B) == pytest.approx(k_tan, abs=tol_k)


def test_static_equilibrium_beyond_the_stops_for_60_and_110_kg() -> None:
    clearance = load_config().seat.end_stop.clearance
    for mass in (60.0, 110.0):
        assert abs(nss_static_equilibrium(mass, 85.0, G, K_S, ALPHA, BETA1, BETA2, B)) > clearance


@pytest.mark.parametrize("mass", [60.0, 72.5, 85.0, 110.0])
def test_adjusted_preload_gives_zero_deflection(mass: float) -> None:
    cfg = load_config(overrides={"seat.mass": mass, "seat.nss.preload": "adjusted"})
    p = seat_params(cfg, "nss")
    assert p.m_adj == mass
    assert p.u_eq == 0.0
    assert p.k_tan == pytest.approx(194.0, abs=0.5)


def test_fixed_preload_seat_params() -> None:
    cfg = load_config(overrides={"seat.mass": 80.0, "seat.nss.preload": "fixed", "seat.nss.m_adj": 85.0})
    p = seat_params(cfg, "nss")
    assert p.m_adj == 85.0
    assert p.u_eq == pytest.approx(0.096, abs=1e-3)
    assert p.p0_minus_mg == pytest.approx(5.0 * cfg.gravity)


@pytest.mark.parametrize("mass", [70.0, 80.0, 85.0, 95.0, 105.0])
@pytest.mark.parametrize("kind", ["passive", "nss"])
def test_seat_force_zero_at_static_equilibrium(mass: float, kind: str) -> None:
    cfg = load_config(overrides={"seat.mass": mass, "seat.nss.preload": "fixed"})
    p = seat_params(cfg, kind)
    f = seat_force(0.0, 0.0, *p.force_args())
    assert abs(f) < 1e-9 * mass * G


def test_seat_force_small_deflection_is_linear_tangent() -> None:
    cfg = load_config(overrides={"seat.mass": 80.0, "seat.nss.preload": "fixed"})
    for kind in ("passive", "nss"):
        p = seat_params(cfg, kind)
        e = 1e-5
        f = seat_force(e, 0.0, *p.force_args())
        assert f == pytest.approx(-p.k_tan * e, rel=1e-3)
        # damper: -c_s ė
        assert seat_force(0.0, 0.1, *p.force_args()) == pytest.approx(-p.c_s * 0.1, rel=1e-9, abs=1e-9)


def test_passive_seat_force_is_hookean_inside_clearance() -> None:
    # the passive seat has its own spring and damper (seat.passive.*), the NSS seat Table 7's
    k_p, c_p = 12345.0, 678.0
    cfg = load_config(overrides={"seat.passive.k_s": k_p, "seat.passive.c_s": c_p})
    p = seat_params(cfg, "passive")
    for e in (-0.05, -0.01, 0.02, 0.059):
        assert seat_force(e, 0.0, *p.force_args()) == pytest.approx(-k_p * e, rel=1e-12)
    assert seat_force(0.0, 0.2, *p.force_args()) == pytest.approx(-c_p * 0.2, rel=1e-12)
    n = seat_params(cfg, "nss")
    assert (n.k_s, n.c_s) == (K_S, 120.0)  # Table 7 for the NSS seat, whatever the passive seat is


def test_seat_damping_follows_the_mechanics_of_the_variant() -> None:
    from compactor_ros.model.seat import seat_damping

    cfg = load_config(overrides={"seat.passive.c_s": 678.0})
    assert seat_damping(cfg, "passive") == seat_damping(cfg, "sac") == 678.0
    assert seat_damping(cfg, "nss") == seat_damping(cfg, "sac+nss") == 120.0  # Table 7
    with pytest.raises(ConfigError, match=r"run\.seat"):
        seat_damping(cfg, "hammock")


@pytest.mark.parametrize("kind", ["passive", "nss"])
def test_friction_never_adds_energy(kind: str) -> None:
    # smooth Coulomb law F_c tanh(ė/v_eps) (docs/model.md, seat friction): the friction part of the seat
    # force has power F·ė <= 0 at every velocity, is odd, bounded by F_c, and tends to ±F_c for |ė| >> v_eps
    from compactor_ros.model.seat import friction_force

    f_c, v_eps = 60.0, 0.01
    cfg = load_config(overrides={"seat.friction.force": f_c, "seat.friction.v_eps": v_eps})
    p = seat_params(cfg, kind)
    p0 = seat_params(load_config(), kind)
    rng = np.random.default_rng(1)
    for e in rng.uniform(-0.05, 0.05, 50):
        for ed in np.concatenate([rng.normal(0.0, 0.05, 40), [0.0, 1e-9, -1e-9, 2.0, -2.0]]):
            ff = seat_force(e, ed, *p.force_args()) - seat_force(e, ed, *p0.force_args())
            assert ff * ed <= 0.0
            assert abs(ff) <= f_c * (1 + 1e-12)
    assert friction_force(1.0, f_c, v_eps) == pytest.approx(f_c, rel=1e-12)
    assert friction_force(-1.0, f_c, v_eps) == pytest.approx(-f_c, rel=1e-12)
    assert friction_force(1e-6, f_c, v_eps) == pytest.approx(f_c / v_eps * 1e-6, rel=1e-6)  # viscous core
    assert friction_force(0.3, 0.0, v_eps) == 0.0


def test_end_stop_sign_slope_and_continuity() -> None:
    cl, k, c = 0.06, 1.0e5, 500.0
    # free travel
    for u in (-0.06, -0.03, 0.0, 0.03, 0.06):
        assert end_stop_force(u, 0.3, cl, k, c) == 0.0
    # continuity of the spring part at the clearance (at rest)
    eps = 1e-9
    assert abs(end_stop_force(cl + eps, 0.0, cl, k, c)) < 1e-3
    assert abs(end_stop_force(-cl - eps, 0.0, cl, k, c)) < 1e-3
    # sign: restoring (positive above, negative below), slope k, odd symmetry
    assert end_stop_force(cl + 0.01, 0.0, cl, k, c) == pytest.approx(k * 0.01)
    assert end_stop_force(-cl - 0.01, 0.0, cl, k, c) == pytest.approx(-k * 0.01)
    assert end_stop_force(cl + 0.01, 0.2, cl, k, c) == pytest.approx(k * 0.01 + c * 0.2)
    assert end_stop_force(-cl - 0.01, -0.2, cl, k, c) == pytest.approx(-(k * 0.01 + c * 0.2))
    # a rubber stop cannot pull: leaving fast gives zero, never a sticking force
    assert end_stop_force(cl + 0.001, -1.0, cl, k, c) == 0.0
    assert end_stop_force(-cl - 0.001, 1.0, cl, k, c) == 0.0


def test_end_stop_enters_seat_force_with_minus_sign() -> None:
    p = seat_params(load_config(), "passive")
    e = p.stop_clearance + 0.01
    f = seat_force(e, 0.0, *p.force_args())
    assert f == pytest.approx(-p.k_s * e - p.stop_k * 0.01)


def test_nan_outside_validity() -> None:
    for u in (C, -C, 1.01 * C, 0.5):
        assert math.isnan(nss_force(u, K_S, ALPHA, BETA1, BETA2, B))
        assert math.isnan(nss_stiffness(u, K_S, ALPHA, BETA1, BETA2, B))
    p = seat_params(load_config(), "nss")
    assert math.isnan(seat_force(0.2, 0.0, *p.force_args()))
    # just inside is finite
    assert math.isfinite(nss_force(0.999 * C, K_S, ALPHA, BETA1, BETA2, B))


def test_no_equilibrium_raises_model_error() -> None:
    # a geometry with beta2 < 1 has no restoring branch: k_s u - F_N(u) -> -inf at |u| -> c
    with pytest.raises(ModelError, match=r"seat\.mass"):
        nss_static_equilibrium(60.0, 85.0, G, K_S, ALPHA, BETA1, 0.9, A / 0.9)


def test_large_mismatch_still_inside_validity() -> None:
    # Table 7's law diverges to +inf at |u| -> c, so even 30 kg on an 85 kg setting has a root inside (-c, c)
    u = nss_static_equilibrium(30.0, 85.0, G, K_S, ALPHA, BETA1, BETA2, B)
    assert 0.15 < u < C
    assert K_S * u - nss_force(u, K_S, ALPHA, BETA1, BETA2, B) == pytest.approx(55.0 * G, rel=1e-9)


def test_unstable_nss_geometry_is_rejected() -> None:
    # alpha = 0.7: k_s [1 - 2 alpha (1 - (beta2 - 1)/beta1)] = -429 N/m at u = 0 (negative: unstable seat)
    k0 = K_S * (1.0 - 2.0 * 0.7 * (1.0 - (BETA2 - 1.0) / BETA1))
    assert k0 < 0
    with pytest.raises(ConfigError, match=r"seat\.nss\.alpha"):
        seat_params(load_config(overrides={"seat.nss.alpha": 0.7}), "nss")
    # the passive mechanics ignore the NSS geometry
    cfg = load_config(overrides={"seat.nss.alpha": 0.7, "seat.passive.k_s": 15000.0})
    assert seat_params(cfg, "passive").k_tan == 15000.0
