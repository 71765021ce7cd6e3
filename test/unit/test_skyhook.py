"""Skyhook (Karnopp) law: ideal force and the semi-active clipping rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compactor_ros.config import load_config
from compactor_ros.control import Skyhook, make_controller


@pytest.fixture(scope="module")
def cfg():
    return load_config(overrides={"run.seat": "sac", "controller.law": "skyhook"})


def test_ideal_command_is_c_sky_times_absolute_velocity(cfg):
    ctrl = make_controller(cfg)
    c_sky = cfg.controller.skyhook_c
    for k, (e, ec, v) in enumerate([(0.01, 0.2, 0.3), (0.0, -0.1, 0.25), (-0.02, 0.0, -0.4)]):
        assert ctrl.update(k * 1e-3, e, ec, v) == pytest.approx(c_sky * v)
    assert Skyhook(cfg).force(-0.1) == pytest.approx(-0.1 * c_sky)
    assert ctrl.last_rules() == []
    assert ctrl.stats()["law"] == "skyhook"
    assert "mean_gains" not in ctrl.stats()


def test_semi_active_skyhook_cases(cfg):
    c = cfg.with_overrides({"controller.actuator": "semi-active"})
    # seat 'sac' keeps the passive seat's own damper (seat.passive.c_s): the one the damper replaces
    c_s = c.seat.passive.c_s
    c_sky, c_min = c.controller.skyhook_c, c.controller.c_min_factor * c_s
    f_max = c.controller.f_max
    ctrl = make_controller(c)
    t = 0.0

    def u(ec, v):
        nonlocal t
        t += 1e-3
        return ctrl.update(t, 0.0, ec, v)

    # z_s' ec > 0: damper gives c_sky z_s' (returned as F_D - c_s ec).
    assert u(0.3, 0.2) == pytest.approx(c_sky * 0.2 - c_s * 0.3)
    # z_s' ec < 0: off state c_min ec.
    assert u(0.3, -0.2) == pytest.approx(c_min * 0.3 - c_s * 0.3)
    # Demand above F_max: capped.
    assert u(-0.3, -0.9) == pytest.approx(-f_max + c_s * 0.3)
    # Demand below the off-state force: c_min |ec|.
    assert u(0.5, 0.01) == pytest.approx(c_min * 0.5 - c_s * 0.5)


def test_semi_active_skyhook_never_injects_energy(cfg):
    c = cfg.with_overrides({"controller.actuator": "semi-active", "controller.lag_s": 0.015})
    ctrl = make_controller(c)
    c_s = c.seat.passive.c_s
    rng = np.random.default_rng(9)
    t = np.arange(0, 3.0, 1e-3)
    ec = 0.2 * np.sin(2 * math.pi * 1.9 * t) + 0.02 * rng.normal(size=t.size)
    v = 0.15 * np.sin(2 * math.pi * 1.9 * t + 1.0)
    for tk, eck, vk in zip(t, ec, v, strict=True):
        f_d = c_s * eck + ctrl.update(float(tk), 0.0, float(eck), float(vk))
        assert f_d * eck >= -1e-12
        assert abs(f_d) <= max(c.controller.f_max, c_s * abs(eck)) + 1e-9
    st = ctrl.stats()
    assert st["injected_energy_J"] <= 0.0
    assert 0.0 < st["clipped_fraction"] < 1.0
