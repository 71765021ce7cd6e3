"""Discrete PID (eq. 19) against the analytic response to a sine, clamp and anti-windup freeze."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compactor_ros.control.pid import PID
from compactor_ros.errors import ModelError


def test_sine_follows_eq19_with_analytic_integral_and_derivative():
    A, f, dt = 0.008, 1.7, 1e-3  # m, Hz, s
    w = 2 * math.pi * f
    kp, ki, kd = 2305.0, 30.0, 2.0  # the paper's Ziegler-Nichols start (informational values)
    pid = PID(integral_limit=math.inf)
    t = np.arange(0, 3.0 + dt / 2, dt)
    u = np.array([pid.step(A * math.sin(w * tk), A * w * math.cos(w * tk), dt, kp, ki, kd) for tk in t])
    want = kp * A * np.sin(w * t) + ki * A * (1 - np.cos(w * t)) / w + kd * A * w * np.cos(w * t)
    # Trapezoidal rule: |error of the integral| <= T A w^2 dt^2 / 12 = 2.3e-7 m s -> 7e-6 N here.
    np.testing.assert_allclose(u, want, rtol=0, atol=1e-5)
    assert pid.integral == pytest.approx(A * (1 - math.cos(w * t[-1])) / w, abs=3e-7)


def test_integral_terms_separately():
    pid = PID()
    # Only k_i: constant e = 0.01 m for 1 s at dt = 0.01 s (first step integrates nothing).
    for _ in range(101):
        u = pid.step(0.01, 0.0, 0.01, 0.0, 5.0, 0.0)
    assert pid.integral == pytest.approx(0.01)
    assert u == pytest.approx(0.05)
    # Only k_d: the measured rate, no differencing.
    assert PID().step(0.3, -0.2, 0.001, 0.0, 0.0, 7.0) == pytest.approx(-1.4)


def test_first_step_integrates_nothing():
    pid = PID()
    pid.step(0.01, 0.0, 0.5, 1.0, 1.0, 0.0)
    assert pid.integral == 0.0
    pid.step(0.03, 0.0, 0.5, 1.0, 1.0, 0.0)
    assert pid.integral == pytest.approx(0.5 * (0.01 + 0.03) * 0.5)


def test_integral_clamp():
    pid = PID(integral_limit=0.05)
    for _ in range(2000):
        pid.step(0.01, 0.0, 0.01, 0.0, 1.0, 0.0)
    assert pid.integral == pytest.approx(0.05)
    for _ in range(4000):
        pid.step(-0.01, 0.0, 0.01, 0.0, 1.0, 0.0)
    assert pid.integral == pytest.approx(-0.05)


def test_freeze_last_undoes_only_the_last_increment():
    pid = PID()
    pid.step(0.0, 0.0, 0.1, 0.0, 1.0, 0.0)
    pid.step(0.02, 0.0, 0.1, 0.0, 1.0, 0.0)
    i1 = pid.integral
    for _ in range(10):
        pid.step(0.02, 0.0, 0.1, 0.0, 1.0, 0.0)
        pid.freeze_last()
        assert pid.integral == i1
    assert pid.n_frozen == 10
    pid.step(0.02, 0.0, 0.1, 0.0, 1.0, 0.0)
    assert pid.integral == pytest.approx(i1 + 0.002)


def test_reset_and_bad_limit():
    pid = PID()
    pid.step(1.0, 0.0, 1.0, 0.0, 1.0, 0.0)
    pid.step(1.0, 0.0, 1.0, 0.0, 1.0, 0.0)
    pid.reset()
    assert pid.integral == 0.0
    with pytest.raises(ModelError, match="integral_limit"):
        PID(integral_limit=0.0)
