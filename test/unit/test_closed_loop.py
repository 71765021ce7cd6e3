"""Closed loop: the controllers on a seat rig, against linear vibration theory.

Two plants:
* an in-test linear seat on a sinusoidally moving floor (exact discretisation, command held over 1 ms),
  independent of compactor_ros.model;
* the project's simulation (``compactor_ros.sim.simulate`` with ``rig.kind = sine``).

Truth: base-excitation transmissibility |a_seat / a_floor| = |k + i c w| / |k - m w^2 + i (c + c_sky) w|.
The paper's PID acts on the suspension deflection with the eq. 18 sign, so near e = ec = 0 (rule Z/Z: K = 0.2)
the Fuzzy-PID is an added spring k_p = 1500 N/m and damper k_d = 4.08 N s/m; the seat becomes stiffer.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from compactor_ros.config import load_config
from compactor_ros.control import make_controller


def transmissibility(k: float, c: float, m: float, f: float, c_sky: float = 0.0) -> float:
    """|a_seat / a_floor| of a linear seat (stiffness k, relative damping c, skyhook c_sky) at f [Hz]."""
    w = 2 * math.pi * f
    return abs(complex(k, c * w)) / abs(complex(k - m * w * w, (c + c_sky) * w))


def mechanics(cfg, seat: str | None = None) -> tuple[float, float, float]:
    """(m, k, c) of a seat variant: the passive seat's own spring and damper (seat.passive) for 'passive'
    and 'sac', Table 7's seat.k_s, seat.c_s for the NSS seats."""
    s = cfg.seat
    if (seat or cfg.run.seat) in ("passive", "sac"):
        return s.mass, s.passive.k_s, s.passive.c_s
    return s.mass, s.k_s, s.c_s


def linear_rig_run(cfg, ctrl, f_hz: float, amp: float, T: float = 16.0, T_eval: float = 4.0):
    """Linear seat (m, k, c of run.seat), floor acc amp sin wt, u_c held over dt; returns a_rms [m/s^2]."""
    m, k, c = mechanics(cfg)
    dt = cfg.run.dt_exchange
    w = 2 * math.pi * f_hz
    # x = [r, r', s, co]: r = z_s - z_cs, floor acc amp*s, s = sin wt, co = cos wt; input u_c.
    A = np.array([[0, 1, 0, 0], [-k / m, -c / m, -amp, 0], [0, 0, 0, w], [0, 0, -w, 0]], dtype=float)
    B = np.array([0, -1 / m, 0, 0], dtype=float)
    M = np.zeros((5, 5))
    M[:4, :4] = A
    M[:4, 4] = B
    E = expm(M * dt)
    Phi, Gam = E[:4, :4], E[:4, 4]
    x = np.array([0.0, amp / w, 0.0, 1.0])  # start on the floor's zero-mean velocity: z_s' = 0
    n = round(T / dt)
    n_eval = round(round(T_eval * f_hz) / f_hz / dt)  # whole periods
    acc = np.empty(n_eval)
    u = 0.0
    for i in range(n):
        r, rd, _s, co = x
        seat_vel = rd - amp / w * co
        if ctrl is not None:
            u = ctrl.update(i * dt, float(r), float(rd), float(seat_vel))
        if i >= n - n_eval:
            acc[i - (n - n_eval)] = (-k * r - c * rd - u) / m
        x = Phi @ x + Gam * u
    return float(np.sqrt(np.mean(acc**2)))


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.mark.parametrize("f_hz", [1.0, 2.0, 4.0])
def test_ideal_skyhook_matches_analytic_transmissibility(cfg, f_hz):
    c = cfg.with_overrides({"run.seat": "sac", "controller.law": "skyhook"})
    amp = 1.0
    got = linear_rig_run(c, make_controller(c), f_hz, amp, T=10.0)
    m, k, cs = mechanics(c)
    T = transmissibility(k, cs, m, f_hz, c.controller.skyhook_c)
    want = T * amp / math.sqrt(2)
    # The 1 ms zero-order hold delays the force by ~dt/2: -0.9 % at 1 Hz, ten times less at dt = 0.1 ms.
    assert got == pytest.approx(want, rel=0.015)


@pytest.mark.parametrize("f_rel", [1.2, 1.4, 2.0])
def test_small_amplitude_fuzzy_pid_is_an_added_spring(cfg, f_rel):
    """At small e, ec only rule Z/Z matters: the seat behaves as k_s + 1500 N/m, c_s + 4.08 N s/m.

    Checked above the passive seat's resonance f_n, where the added spring changes a_rms by 7-12 %.
    """
    c = cfg.with_overrides({"run.seat": "sac"})
    m, k, cs = mechanics(c)
    f_hz = f_rel * math.sqrt(k / m) / (2 * math.pi)
    amp = 0.004  # m/s^2: e ~ 0.1 mm, ec ~ 1 mm/s, far inside the Z sets
    got = linear_rig_run(c, make_controller(c), f_hz, amp, T=18.0)
    want = transmissibility(k + 1500.0, cs + 4.08, m, f_hz) * amp / math.sqrt(2)
    passive = transmissibility(k, cs, m, f_hz) * amp / math.sqrt(2)
    assert got == pytest.approx(want, rel=0.02)
    assert abs(got - passive) > 0.5 * abs(want - passive) > 0.02 * passive  # visible, not a no-op


def _sim(cfg, seat: str, f_hz: float, amp: float, **over):
    from compactor_ros.sim import simulate

    o = {"rig.kind": "sine", "rig.freq_hz": f_hz, "rig.amp_ms2": amp, "run.seat": seat,
         "run.duration_s": 8.0, "run.warmup_s": 12.0}
    o.update(over)
    return simulate(cfg.with_overrides(o))


@pytest.mark.parametrize(("seat", "k_add", "c_add"), [("passive", 0.0, 0.0), ("sac", 1500.0, 4.08)])
def test_sim_rig_small_amplitude_matches_linear_theory(cfg, seat, k_add, c_add):
    f_hz, amp = 2.0, 0.004
    res = _sim(cfg, seat, f_hz, amp)
    m, k, cs = mechanics(cfg, seat)
    T = transmissibility(k + k_add, cs + c_add, m, f_hz)
    want = T * amp / math.sqrt(2)
    assert float(np.sqrt(np.mean(res.seat_acc**2))) == pytest.approx(want, rel=0.03)


def test_sim_rig_nss_quasi_zero_stiffness_is_lost_to_k_p(cfg):
    """NSS at u = 0: 194 N/m (0.24 Hz; docs/model.md, NSS seat); Fuzzy-PID: 194 + 1500 N/m (0.71 Hz)."""
    k_nss = cfg.seat.k_s * (1 - 2 * cfg.seat.nss.alpha * (1 - (cfg.seat.nss.beta2 - 1) / cfg.seat.nss.beta1))
    assert k_nss == pytest.approx(194.0, abs=1.0)
    f_hz, amp = 1.0, 0.004
    m, cs = cfg.seat.mass, cfg.seat.c_s
    for seat, k in (("nss", k_nss), ("sac+nss", k_nss + 1500.0)):
        res = _sim(cfg, seat, f_hz, amp, **{"run.warmup_s": 16.0})
        want = transmissibility(k, cs + (4.08 if seat == "sac+nss" else 0.0), m, f_hz) * amp / math.sqrt(2)
        assert float(np.sqrt(np.mean(res.seat_acc**2))) == pytest.approx(want, rel=0.05), seat


def test_sim_rig_direction_follows_the_added_spring(cfg):
    """Full rig amplitude (1 m/s^2): the stiffer (SAC) seat helps below its resonance, hurts above it.

    Linear theory for the passive seat's own k, c with + 1500 N/m: 3 % lower a_rms at 0.7 f_n, 12 % higher
    at 1.4 f_n; the simulated seats must move the same way.
    """
    m, k, c = mechanics(cfg, "passive")
    f_n = math.sqrt(k / m) / (2 * math.pi)
    a = {}
    for f_hz in (0.7 * f_n, 1.4 * f_n):
        theory = transmissibility(k + 1500.0, c + 4.08, m, f_hz) / transmissibility(k, c, m, f_hz)
        for seat in ("passive", "sac"):
            a[seat] = float(np.sqrt(np.mean(_sim(cfg, seat, f_hz, 1.0).seat_acc ** 2)))
        assert (a["sac"] < a["passive"]) == (theory < 1.0), f_hz
        assert abs(a["sac"] / a["passive"] - 1.0) > 0.3 * abs(theory - 1.0), f_hz


@pytest.mark.parametrize("law", ["fuzzy-pid", "skyhook"])
def test_sim_semi_active_never_injects_energy(cfg, law):
    res = _sim(cfg, "sac", 1.5, 1.5, **{"controller.actuator": "semi-active", "controller.law": law,
                                      "controller.lag_s": 0.01, "run.warmup_s": 2.0})
    cs = mechanics(cfg, "sac")[2]
    f_d = cs * res.ec + res.u  # total damper force the plant applies
    assert np.all(f_d * res.ec >= -1e-9)
    assert np.all(np.abs(f_d) <= np.maximum(cfg.controller.f_max, cs * np.abs(res.ec)) + 1e-9)
    st = res.controller_stats
    assert st["injected_energy_J"] <= 0.0
    assert 0.0 < st["clipped_fraction"] < 1.0
