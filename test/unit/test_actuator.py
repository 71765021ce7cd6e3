"""Semi-active damper rule (docs/model.md, controlled seat): dissipativity, bounds, exact first-order lag."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from compactor_ros.control.actuator import FirstOrderLag, IdealActuator, SemiActiveDamper, semi_active_force
from compactor_ros.errors import ModelError

C_MIN, F_MAX = 120.0, 1000.0


@pytest.mark.parametrize(
    ("f_star", "ec", "want"),
    [
        (300.0, 0.5, 300.0),  # dissipative, feasible: realised as asked
        (-300.0, -0.5, -300.0),
        (30.0, 0.5, 60.0),  # below the off-state c_min |ec| = 60 N: at least the passive force
        (5000.0, 0.5, 1000.0),  # above F_max: capped
        (-5000.0, -0.5, -1000.0),
        (5000.0, 10.0, 1200.0),  # c_min |ec| = 1200 N > F_max: the off state bounds it
        (300.0, -0.5, -60.0),  # would inject energy: off state c_min ec
        (-300.0, 0.5, 60.0),
        (300.0, 0.0, 0.0),
        (0.0, 0.3, 36.0),
    ],
)
def test_rule_cases(f_star, ec, want):
    assert semi_active_force(f_star, ec, C_MIN, F_MAX) == pytest.approx(want)


def test_random_forces_are_dissipative_bounded_and_exact_when_feasible():
    rng = np.random.default_rng(11)
    f = rng.normal(0, 800, 20000)
    v = rng.normal(0, 0.4, 20000)
    for fs, ec in zip(f, v, strict=True):
        fd = semi_active_force(fs, ec, C_MIN, F_MAX)
        assert fd * ec >= 0.0
        assert abs(fd) <= max(F_MAX, C_MIN * abs(ec)) + 1e-9
        if fs * ec > 0 and C_MIN * abs(ec) <= abs(fs) <= F_MAX:
            assert fd == fs


def test_lag_step_response_matches_analytic_solution():
    tau, dt, x = 0.012, 1e-3, 250.0
    lag = FirstOrderLag(tau)
    means = [lag.step(x, dt) for _ in range(50)]
    T = 50 * dt
    assert lag.y == pytest.approx(x * (1 - math.exp(-T / tau)), rel=1e-12)
    # Returned values are interval means: their sum * dt is the exact impulse of the lagged force.
    assert sum(means) * dt == pytest.approx(x * (T - tau * (1 - math.exp(-T / tau))), rel=1e-12)


def test_lag_with_varying_demand_matches_ode_solution():
    tau, dt = 0.008, 2e-3
    rng = np.random.default_rng(5)
    demand = rng.normal(0, 100, 40)
    lag = FirstOrderLag(tau)
    y = 0.0
    for k, d in enumerate(demand):
        mean = lag.step(float(d), dt)
        sol = solve_ivp(lambda _t, s, d=d: [(d - s[0]) / tau, s[0]], (0, dt), [y, 0.0],
                        rtol=1e-11, atol=1e-11)
        y = sol.y[0, -1]
        assert lag.y == pytest.approx(y, abs=1e-7), k
        assert mean == pytest.approx(sol.y[1, -1] / dt, abs=1e-7), k


def test_no_lag_is_pass_through_and_bad_tau():
    lag = FirstOrderLag(0.0)
    assert lag.step(3.5, 1e-3) == 3.5
    assert IdealActuator(0.0).apply(-42.0, 1e-3) == -42.0
    with pytest.raises(ModelError, match="lag_s"):
        FirstOrderLag(-1.0)
    with pytest.raises(ModelError):
        SemiActiveDamper(120.0, 0.0)


@pytest.mark.parametrize("lag_s", [0.0, 0.01])
def test_semi_active_damper_with_lag_stays_dissipative_and_bounded(lag_s):
    d = SemiActiveDamper(C_MIN, F_MAX, lag_s)
    t = np.arange(0, 2.0, 1e-3)
    ec = 0.3 * np.sin(2 * math.pi * 3 * t) + 0.05 * np.sin(2 * math.pi * 17 * t)
    f_star = 1500 * np.sin(2 * math.pi * 2.2 * t + 0.4)
    n_clip = 0
    for fs, v in zip(f_star, ec, strict=True):
        fd = d.apply(float(fs), float(v), 1e-3)
        n_clip += d.last_clipped
        assert fd * v >= 0.0
        assert abs(fd) <= max(F_MAX, C_MIN * abs(v)) + 1e-9
        assert abs(fd) >= C_MIN * abs(v) - 1e-9  # never below the off state
    assert 0 < n_clip < len(t)


def test_semi_active_lag_delays_the_yield_force():
    d = SemiActiveDamper(C_MIN, F_MAX, 0.01)
    # Constant positive velocity and a feasible demand of 500 N: the yield part (500 - 12 N) rises with tau.
    out = [d.apply(500.0, 0.1, 1e-3) for _ in range(100)]
    visc = C_MIN * 0.1
    assert out[0] < 60.0
    # Mean over the 100th interval of y(t) = m (1 - exp(-t / tau)), m = 500 N - visc, t in [99, 100] ms.
    m, tau, dt = 500.0 - visc, 0.01, 1e-3
    mean_100 = m * (1 - tau / dt * (math.exp(-99 * dt / tau) - math.exp(-100 * dt / tau)))
    assert out[-1] == pytest.approx(visc + mean_100, rel=1e-9)
